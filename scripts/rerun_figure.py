"""docs/img/rerun_view.png: what ``stereonav demo --rerun`` logs, rendered with matplotlib.

Rerun's viewer cannot run headless, so this draws the same data (the left image, the predicted
voxels as boxes seen from above in the robot frame, the map with the path and the goal) from a
short run of the shipped SNN, through the logger's own conversions (``voxels_to_boxes``).

    MUJOCO_GL=egl python scripts/rerun_figure.py [--steps 40] [--out docs/img/rerun_view.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scene", default="apartment_5")
    ap.add_argument("--steps", type=int, default=40)
    ap.add_argument("--out", type=Path, default=Path("docs/img/rerun_view.png"))
    args = ap.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import PatchCollection
    from matplotlib.patches import Rectangle

    from stereonav import constants as K
    from stereonav.envs import PointNavEnv
    from stereonav.envs.episodes import episodes_for_scene
    from stereonav.evaluation.rerun_log import predicted_voxels, voxels_to_boxes
    from stereonav.evaluation.runner import run_episode
    from stereonav.pipeline.agents import make_agent

    agent = make_agent("snn")
    env = PointNavEnv(scene=args.scene, camera=agent.camera, max_steps=args.steps)
    last: dict = {}
    try:
        ep = episodes_for_scene(args.scene, 1)[0]
        rec = run_episode(env, agent, ep, on_step=lambda step, obs, info, traj: last.update(step=step, obs=obs))
        occ = env.occupancy_map
    finally:
        env.close()
    obs = last["obs"]
    centres, half = voxels_to_boxes(predicted_voxels(agent, obs), agent.grid, agent.camera.baseline)

    fig, axes = plt.subplots(1, 3, figsize=(13, 4.2), gridspec_kw={"width_ratios": [1.6, 1, 1.2]})
    axes[0].imshow(obs[K.LEFT])
    axes[0].set_title(f"camera/left (step {last['step']})")
    axes[0].axis("off")
    ax = axes[1]  # robot frame from above: x forward up the plot, y left to the left
    order = np.argsort(centres[:, 2])
    cmap = plt.get_cmap("viridis")
    zmax = max(1e-6, float(centres[:, 2].max())) if len(centres) else 1.0
    boxes = [Rectangle((-c[1] - h[1], c[0] - h[0]), 2 * h[1], 2 * h[0]) for c, h in zip(centres[order], half[order])]
    ax.add_collection(PatchCollection(boxes, facecolors=cmap(centres[order, 2] / zmax), edgecolors="none"))
    ax.plot([0], [0], marker="^", color="tab:green", markersize=10)
    ax.set_xlim(-3.3, 3.3)
    ax.set_ylim(-0.2, 6.5)
    ax.set_aspect("equal")
    ax.set_xlabel("left ← y (m) → right")
    ax.set_ylabel("x forward (m)")
    ax.set_title(f"robot/voxels/predicted (from above, {len(centres)} boxes,\ncoloured by height)", fontsize=10)
    ax = axes[2]
    ax.imshow(occ.grid, origin="lower", cmap="gray_r", extent=occ.extent, vmin=0, vmax=2.5)
    traj = np.asarray(rec["trajectory"])
    ax.plot(traj[:, 0], traj[:, 1], color=(30 / 255, 110 / 255, 230 / 255), lw=2, label="map/path")
    ax.plot(*traj[-1, :2], "o", color="tab:green", label="map/robot")
    ax.plot(*ep.goal[:2], "o", color="tab:red", markersize=9, label="map/goal")
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(f"map/occupancy ({args.scene})")
    ax.set_xticks([])
    ax.set_yticks([])
    fig.suptitle("stereonav demo --rerun: the logged data, rendered with matplotlib (not a Rerun screenshot)", fontsize=11)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
