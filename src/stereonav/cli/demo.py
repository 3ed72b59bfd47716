"""``stereonav demo``: a model shipped in the package drives a few novel-scene episodes.

Needs no data and no flags: the shipped SNN from the stereo pair (the paper's method), or with
``--method gt-grid`` the shipped ground-truth-grid policy of the default recipe (waypoint-guided). Prints SR / SPL / NE, and writes a top-down trajectory plot per scene
(success green, failure red, light → dark along time) and an animation of the left image, the
predicted voxels (seen from above) and the map.
"""

from __future__ import annotations

import argparse
from pathlib import Path

DEFAULT_SCENES = ("apartment_5", "office_0", "cafe_0")
END_HOLD_SECONDS = 2.0  # the GIF holds each episode's last frame, with its outcome, this long


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("stereonav_demo"), help="output directory")
    p.add_argument("--scenes", nargs="+", default=list(DEFAULT_SCENES), help="scenes to drive in (novel by default)")
    p.add_argument("--episodes-per-scene", type=int, default=1, help="fixed episodes per scene")
    from stereonav.pipeline.agents import shipped_methods

    p.add_argument("--method", choices=shipped_methods(), default="snn",
                   help="snn: StereoVoxelNet from the stereo pair; gt-grid: the policy on ground-truth voxels "
                        "(the upper bound, simulation only)")
    p.add_argument("--checkpoint", default=None, help="a checkpoint of --method (default: the one shipped in the package)")
    from stereonav.constants import DEPLOYABLE_GUIDE_VOXELS

    p.add_argument("--guide-voxels", choices=DEPLOYABLE_GUIDE_VOXELS, default="own",
                   help="snn: what the waypoint guide maps (as for `stereonav eval`); sgbm-fallback, SGBM's map's "
                        "path where the SNN's own map has none, reaches more goals in new scenes (docs/models.md)")
    p.add_argument("--no-animation", action="store_true", help="skip the GIF (faster)")
    p.add_argument("--frame-stride", type=int, default=3, help="animate every k-th control step")
    p.add_argument("--max-steps", type=int, default=300, help="step limit per demo episode")
    p.add_argument("--rerun", type=Path, default=None, metavar="FILE.rrd",
                   help="also log every step to a Rerun recording: images, voxels, map and path, goal, commands "
                        "(docs/rerun.md; needs pip install -e .[rerun]); open it with `rerun FILE.rrd`")


def _voxel_top_view(prob, size: int, hfov_deg: float = 90.0, extent_m: float = 6.4):
    """(n, n, n) occupancy probabilities [x, y, z] → (size, size, 3) uint8, seen from above.

    Forward (z) is up the image and left (x) is left, so the camera sits at the bottom centre;
    drawn on it: the robot and its heading, the camera's field of view and a metric scale, since
    a bare grid of grey cells does not say where the robot is or how far anything is.
    """
    import cv2
    import numpy as np

    top = np.asarray(prob, dtype=np.float32).max(axis=1)  # (X, Z): max over height
    img = (255 * (1.0 - top.T[::-1, ::-1])).astype(np.uint8)  # rows: far → near; cols: left → right
    img = cv2.resize(img, (size, size), interpolation=cv2.INTER_NEAREST)
    img = np.repeat(img[:, :, None], 3, axis=2)
    px_per_m = size / extent_m
    cam = (size // 2, size - 1)
    # field of view: the two edges of the camera's horizontal view, to the edge of the grid
    half = np.deg2rad(hfov_deg) / 2.0
    reach = 2.0 * size
    for sgn in (-1, 1):
        end = (int(cam[0] + sgn * reach * np.sin(half)), int(cam[1] - reach * np.cos(half)))
        cv2.line(img, cam, end, (60, 150, 230), 1, cv2.LINE_AA)
    # range rings every 2 m
    for r_m in np.arange(2.0, extent_m + 1e-6, 2.0):
        cv2.ellipse(img, cam, (int(r_m * px_per_m),) * 2, 0, 180, 360, (200, 200, 200), 1, cv2.LINE_AA)
    # the robot: a triangle pointing forward (its heading)
    r = max(4, size // 30)
    tri = np.array([[cam[0], cam[1] - 2 * r], [cam[0] - r, cam[1]], [cam[0] + r, cam[1]]], np.int32)
    cv2.fillPoly(img, [tri], (20, 160, 20), cv2.LINE_AA)
    # scale bar, 1 m
    x0, y0 = 6, size - 8
    cv2.line(img, (x0, y0), (x0 + int(px_per_m), y0), (200, 30, 30), 2)
    cv2.putText(img, "1 m", (x0, y0 - 5), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (200, 30, 30), 1, cv2.LINE_AA)
    cv2.putText(img, f"rings 2 m, fov {hfov_deg:.0f} deg", (4, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.32, (90, 90, 90), 1,
                cv2.LINE_AA)
    return img


def episode_outcome(rec: dict, max_steps: int) -> str:
    """Why an episode ended, with the step: success, a collision, or the step limit."""
    if rec["success"]:
        return f"success at step {rec['steps']}"
    if rec.get("collisions", 0) > 0:
        return f"collision at step {rec['steps']}"
    if rec["steps"] >= max_steps:
        return f"step limit ({max_steps} steps)"
    return f"stopped at step {rec['steps']}"


def write_gif(path, frames, durations_s) -> None:
    """An animated GIF with per-frame delays in seconds (imageio's pillow writer takes milliseconds)."""
    import imageio.v2 as imageio

    imageio.mimsave(path, frames, duration=[max(20, int(round(1000 * d))) for d in durations_s], loop=0)


def _map_view(occ, trajectory, goal, size: int, end: str | None = None):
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
    if end is not None and len(pts):  # where the episode ended: a ring on success, a cross otherwise
        c, r = tuple(int(v) for v in pts[-1]), 4 * thick
        if end == "success":
            cv2.circle(img, c, r, (20, 160, 20), thick, cv2.LINE_AA)
        else:
            cv2.line(img, (c[0] - r, c[1] - r), (c[0] + r, c[1] + r), (220, 30, 30), thick, cv2.LINE_AA)
            cv2.line(img, (c[0] - r, c[1] + r), (c[0] + r, c[1] - r), (220, 30, 30), thick, cv2.LINE_AA)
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
    n_episodes = len(args.scenes) * args.episodes_per_scene
    # first, before the slow imports and the model: what is happening and how much of it
    what = {"snn": "SNN", "gt-grid": "ground-truth-grid policy"}[args.method]
    print(f"stereonav demo: loading the {'shipped ' + what if args.checkpoint is None else args.checkpoint} and "
          f"{len(args.scenes)} scene{'s' * (len(args.scenes) != 1)}; {n_episodes} episode{'s' * (n_episodes != 1)} ({', '.join(args.scenes)} × {args.episodes_per_scene}, "
          f"at most {args.max_steps} steps each) -> {args.out}/", flush=True)
    import json

    import numpy as np
    import torch

    from stereonav import constants as K
    from stereonav.envs import PointNavEnv
    from stereonav.envs.episodes import episodes_for_scene
    from stereonav.evaluation.report import plot_scene_trajectories
    from stereonav.evaluation.runner import run_episode
    from stereonav.evaluation.summary import format_summary, summarize
    from stereonav.pipeline.agents import make_agent
    from stereonav.policy.agent import LearnedAgent
    from stereonav.sim.scenes import get_scene
    from stereonav.sim.world import World

    logger = None
    if args.rerun is not None:  # before the model loads: a missing SDK is said at once
        from stereonav.evaluation.rerun_log import RerunLogger, predicted_voxels

        logger = RerunLogger(args.rerun)
    agent = make_agent(args.method, args.checkpoint, guide_voxels=args.guide_voxels)
    assert isinstance(agent, LearnedAgent)  # the demo's methods (snn, gt-grid) are learned
    gt = K.VOXELS in agent.needs  # an agent on ground-truth voxels (simulation only)
    camera = agent.camera
    if logger is not None:
        logger.grid, logger.baseline = agent.grid, camera.baseline
    period = float(getattr(agent.robot, "control_period", 0.2))
    args.out.mkdir(parents=True, exist_ok=True)
    world = World(camera, agent.robot)
    frames, durations, records = [], [], []
    try:
        for scene in args.scenes:
            env = PointNavEnv(scene=scene, camera=camera, world=world, max_steps=args.max_steps,
                              with_voxels=gt)
            for ep in episodes_for_scene(scene, args.episodes_per_scene, world=world):
                last: dict = {}

                def frame(step, obs, traj, caption, end=None, env=env, ep=ep):
                    if gt:
                        prob = np.asarray(obs[K.VOXELS], np.float32)
                    else:
                        with torch.inference_mode():
                            levels = agent.model.predict_voxels(agent.batch(obs), only_finest=True)
                        prob = levels[max(levels)][0].float().numpy()
                    vox = _voxel_top_view(prob, camera.height, camera.hfov_deg)
                    mp = _map_view(env.occupancy_map, traj, ep.goal, 2 * camera.height, end=end)
                    return _compose(obs[K.LEFT], vox, mp, caption)

                def capture(step, obs, info, traj, scene=scene, ep=ep, last=last, env=env):
                    last.update(step=step, obs=obs)
                    if logger is not None:
                        logger.sim_step(step, obs, info, env, None if gt else predicted_voxels(agent, obs))
                    if args.no_animation or step % args.frame_stride:
                        return
                    caption = (f"{scene} ep {ep.episode_id}  step {step}  d={info['distance_to_goal']:.2f} m"
                               f"   left | {'ground-truth' if gt else 'predicted'} voxels (top) | map")
                    frames.append(frame(step, obs, traj, caption))
                    durations.append(period * args.frame_stride)

                if logger is not None:
                    logger.new_episode(f"{scene} episode {ep.episode_id}")
                rec = run_episode(env, agent, ep, on_step=capture,
                                  on_action=None if logger is None else lambda step, action: logger.command(action))
                outcome = episode_outcome(rec, args.max_steps)
                rec.update(method=args.method, split=get_scene(scene).split, outcome=outcome,
                           guide_voxels=args.guide_voxels)
                if logger is not None:
                    logger.text(f"{scene} episode {ep.episode_id}: {outcome}")
                records.append(rec)
                if not args.no_animation and last:  # the end, held, with why it ended
                    caption = f"{scene} ep {ep.episode_id}  END: {outcome}  NE {rec['navigation_error']:.2f} m"
                    frames.append(frame(last["step"], last["obs"], rec["trajectory"], caption,
                                        end="success" if rec["success"] else "failure"))
                    durations.append(END_HOLD_SECONDS)
                print(f"{scene} episode {ep.episode_id}: {outcome}, SPL {rec['spl']:.2f}, "
                      f"NE {rec['navigation_error']:.2f} m", flush=True)
            plot_scene_trajectories(scene, get_scene(scene).split,
                                    {args.method: [r for r in records if r["scene"] == scene]},
                                    args.out / f"trajectories_{scene}.png", occupancy_map=env.occupancy_map)
    finally:
        world.close()
        if logger is not None:
            logger.close()
    summary = summarize(records)
    print()
    print(format_summary(summary))
    (args.out / "episodes.jsonl").write_text("".join(json.dumps(r) + "\n" for r in records))
    if frames:
        write_gif(args.out / "demo.gif", frames, durations)
    print(f"\nwrote {args.out}/: trajectories_<scene>.png" + (", demo.gif" if frames else "") + ", episodes.jsonl"
          + (f"; and {args.rerun} (open it with: rerun {args.rerun})" if args.rerun is not None else ""))
    return 0
