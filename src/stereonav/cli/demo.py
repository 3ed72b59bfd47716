"""``stereonav demo``: the SNN shipped in the package drives a few novel-scene episodes.

Needs no data and no flags. Prints SR / SPL / NE, and writes a top-down trajectory plot per scene
(success green, failure red, light → dark along time) and an animation of the left image, the
predicted voxels (seen from above) and the map.
"""

from __future__ import annotations

import argparse
from pathlib import Path

DEFAULT_SCENES = ("apartment_5", "office_0", "cafe_0")


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("stereonav_demo"), help="output directory")
    p.add_argument("--scenes", nargs="+", default=list(DEFAULT_SCENES), help="scenes to drive in (novel by default)")
    p.add_argument("--episodes-per-scene", type=int, default=1, help="fixed episodes per scene")
    p.add_argument("--checkpoint", default=None, help="an SNN checkpoint (default: the one shipped in the package)")
    p.add_argument("--no-animation", action="store_true", help="skip the GIF (faster)")
    p.add_argument("--frame-stride", type=int, default=3, help="animate every k-th control step")
    p.add_argument("--max-steps", type=int, default=300, help="step limit per demo episode")


def _voxel_top_view(prob, size: int):
    """(n, n, n) occupancy probabilities [x, y, z] → (size, size, 3) uint8, seen from above (z up the image, x left)."""
    import cv2
    import numpy as np

    top = np.asarray(prob, dtype=np.float32).max(axis=1)  # (X, Z): max over height
    img = (255 * (1.0 - top.T[::-1, ::-1])).astype(np.uint8)  # rows: far → near; cols: left → right
    img = cv2.resize(img, (size, size), interpolation=cv2.INTER_NEAREST)
    return np.repeat(img[:, :, None], 3, axis=2)


def _map_view(occ, trajectory, goal, size: int):
    """The top-down map with the path so far, letterboxed to (size, size, 3) uint8.

    The map is scaled first and the path drawn on the scaled image: drawn on the cell grid and
    then resized, a thin line loses pixels and the trail looked faint and broken.
    """
    import cv2
    import numpy as np

    base = np.where(occ.grid[::-1], 60, 235).astype(np.uint8)
    rows, cols = occ.grid.shape
    scale = size / max(rows, cols)
    h, w = max(1, int(rows * scale)), max(1, int(cols * scale))
    img = cv2.resize(np.repeat(base[:, :, None], 3, axis=2), (w, h), interpolation=cv2.INTER_NEAREST)

    def px(xy):
        rc = occ.world_to_cell(np.asarray(xy[:2]))
        return int((rc[1] + 0.5) * scale), int((rows - 1 - rc[0] + 0.5) * scale)

    pts = np.array([px(p) for p in trajectory], dtype=np.int32)
    thick = max(2, round(size / 120))
    if len(pts) > 1:
        cv2.polylines(img, [pts], False, (30, 110, 230), thick, cv2.LINE_AA)
    cv2.circle(img, px(goal), 2 * thick + 1, (220, 40, 40), -1, cv2.LINE_AA)
    if len(pts):
        cv2.circle(img, tuple(int(v) for v in pts[-1]), 2 * thick, (20, 160, 20), -1, cv2.LINE_AA)
    canvas = np.full((size, size, 3), 255, np.uint8)  # letterboxed: every frame of the GIF has one size
    y0, x0 = (size - h) // 2, (size - w) // 2
    canvas[y0:y0 + h, x0:x0 + w] = img
    return canvas


def _compose(left, vox, mp, caption: str):
    import cv2
    import numpy as np

    h = left.shape[0]
    vox = cv2.resize(vox, (h, h), interpolation=cv2.INTER_NEAREST)
    scale = h / mp.shape[0]
    mp = cv2.resize(mp, (max(1, int(mp.shape[1] * scale)), h), interpolation=cv2.INTER_NEAREST)
    frame = np.concatenate([left, np.full((h, 4, 3), 255, np.uint8), vox, np.full((h, 4, 3), 255, np.uint8), mp], axis=1)
    bar = np.full((22, frame.shape[1], 3), 255, np.uint8)
    cv2.putText(bar, caption, (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    return np.concatenate([bar, frame], axis=0)


def run(args: argparse.Namespace) -> int:
    import json

    import numpy as np
    import torch

    from stereonav import constants as K
    from stereonav.envs import PointNavEnv
    from stereonav.envs.episodes import episodes_for_scene
    from stereonav.evaluation.agents import make_agent
    from stereonav.evaluation.runner import run_episode
    from stereonav.evaluation.report import plot_scene_trajectories
    from stereonav.evaluation.summary import format_summary, summarize
    from stereonav.sim.scenes import get_scene
    from stereonav.sim.world import World

    agent = make_agent("snn", args.checkpoint)
    camera = agent.camera
    args.out.mkdir(parents=True, exist_ok=True)
    world = World(camera, agent.robot)
    frames, records = [], []
    try:
        for scene in args.scenes:
            env = PointNavEnv(scene=scene, resolution=camera.resolution, world=world, max_steps=args.max_steps)
            for ep in episodes_for_scene(scene, args.episodes_per_scene, world=world):
                def capture(step, obs, info, traj, scene=scene, ep=ep, env=env):
                    if args.no_animation or step % args.frame_stride:
                        return
                    with torch.inference_mode():
                        prob = agent.model.predict_voxels(agent.batch(obs), only_finest=True)
                        prob = prob[max(prob)] if isinstance(prob, dict) else prob
                    vox = _voxel_top_view(prob[0].float().numpy(), camera.height)
                    mp = _map_view(env.occupancy_map, traj, ep.goal, 2 * camera.height)
                    caption = (f"{scene} ep {ep.episode_id}  step {step}  d={info['distance_to_goal']:.2f} m"
                               "   left | predicted voxels (top) | map")
                    frames.append(_compose(obs[K.LEFT], vox, mp, caption))

                rec = run_episode(env, agent, ep, on_step=capture)
                rec.update(method="snn", split=get_scene(scene).split)
                records.append(rec)
                print(f"{scene} episode {ep.episode_id}: {'success' if rec['success'] else 'failure'} "
                      f"after {rec['steps']} steps, SPL {rec['spl']:.2f}, NE {rec['navigation_error']:.2f} m", flush=True)
            plot_scene_trajectories(scene, get_scene(scene).split, {"snn": [r for r in records if r["scene"] == scene]},
                                    args.out / f"trajectories_{scene}.png", occupancy_map=env.occupancy_map)
    finally:
        world.close()
    summary = summarize(records)
    print()
    print(format_summary(summary))
    (args.out / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    if frames:
        import imageio.v2 as imageio

        imageio.mimsave(args.out / "demo.gif", frames, duration=0.2 * args.frame_stride, loop=0)
    print(f"\nwrote {args.out}/: trajectories_<scene>.png" + (", demo.gif" if frames else "") + ", episodes.jsonl")
    return 0
