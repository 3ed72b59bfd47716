"""The figure of docs/models.md, "What the voxels cost the robot": one validation episode of a guided
SNN agent, its guide's odometry-fused map from the SNN's voxels beside the map a guide on
ground-truth voxels builds over the same steps.

    python scripts/guide_map_figure.py CHECKPOINT SCENE INDEX OUT.png

Prints, per step, both guides' waypoints (distance, bearing), then writes the figure.
"""

from __future__ import annotations

import argparse

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from stereonav.atomic import save_figure
from stereonav.constants import VOXELS
from stereonav.evaluation.runner import make_eval_env, plan_episodes, run_episode
from stereonav.expert.guidance import make_path_guide
from stereonav.geometry.robot import RobotSpec
from stereonav.navigation import planner as P
from stereonav.pipeline.agents import make_agent
from stereonav.sim.world import World


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint")
    ap.add_argument("scene")
    ap.add_argument("index", type=int, help="which validation episode of the scene (0 = the first)")
    ap.add_argument("out")
    args = ap.parse_args()

    agent = make_agent("snn", args.checkpoint)
    guide = agent._guide
    if guide is None:
        raise SystemExit(f"{args.checkpoint} is not waypoint-guided")
    world = World(agent.camera, RobotSpec())
    episode = [e for _, e in plan_episodes([args.scene], args.index + 1, "val", world, set())][args.index]
    env = make_eval_env(args.scene, agent.camera, {VOXELS}, True, 500, world)
    shadow = make_path_guide(None, "gt", agent.camera, agent.grid)  # fed the same steps, never drives

    own_waypoint, own_reset = guide.waypoint, guide.reset

    def waypoint(obs, info, voxels=None):
        w = own_waypoint(obs, info, voxels=voxels)
        ws = shadow.waypoint(obs, info, voxels=np.asarray(obs[VOXELS]))
        print(f"step {shadow.steps:3d}  SNN guide d={w[0]:.2f} m {np.degrees(np.arctan2(w[2], w[1])):+6.1f}°   "
              f"ground-truth guide d={ws[0]:.2f} m {np.degrees(np.arctan2(ws[2], ws[1])):+6.1f}°")
        return w

    def reset(info):
        own_reset(info)
        shadow.reset(info)

    guide.waypoint, guide.reset = waypoint, reset
    try:
        rec = run_episode(env, agent, episode)
    finally:
        world.close()
    print(f"success {rec['success']}, collisions {rec['collisions']}, steps {rec['steps']}")

    start = np.asarray(rec["start"], dtype=np.float64)
    rel = np.array([P.relative_pose(start, p) for p in rec["trajectory"]])  # (T, 3) in the start frame
    goal = P.relative_pose(start, np.array([*rec["goal"], 0.0]))[:2]
    lo = np.minimum(rel[:, :2].min(0), goal) - 1.0
    hi = np.maximum(rel[:, :2].max(0), goal) + 1.0
    fig, axs = plt.subplots(1, 2, figsize=(11, 5.2))
    panels = ((axs[0], guide, "the guide's map from SNN's voxels (what it drove on)"),
              (axs[1], shadow, "the same steps mapped from ground-truth voxels"))
    for ax, g, title in panels:
        occ = g.map.occupancy_map(g.config.miss_weight)
        rows, cols = occ.grid.shape
        ax.imshow(occ.grid, origin="lower", cmap="Greys",
                  extent=(occ.origin[0], occ.origin[0] + cols * occ.resolution,
                          occ.origin[1], occ.origin[1] + rows * occ.resolution))
        ax.plot(rel[:, 0], rel[:, 1], "r-", lw=2, label="robot (SNN agent)")
        ax.plot(rel[-1, 0], rel[-1, 1], "rx", ms=12, mew=3, label="collision" if rec["collisions"] else "end")
        if g.path is not None:
            ax.plot(g.path[:, 0], g.path[:, 1], "b.-", label="the guide's A* path at the end")
        ax.plot(*goal, "g*", ms=14, label="goal")
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal")
        ax.set_title(title)
        ax.set_xlabel("x (m, start frame)")
        ax.set_ylabel("y (m)")
    axs[0].legend(loc="upper left", fontsize=8)
    fig.suptitle(f"{args.scene}, validation episode {episode.episode_id}: fused obstacle maps after "
                 f"{rec['steps']} steps")
    fig.tight_layout()
    save_figure(fig, args.out, dpi=80)


if __name__ == "__main__":
    main()
