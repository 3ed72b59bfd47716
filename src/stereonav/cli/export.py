"""``stereonav export``: a checkpoint → an ONNX export directory, checked against PyTorch on rendered frames."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def configure(p: argparse.ArgumentParser) -> None:
    # the constants and the registry, not stereonav.policy.export: that imports torch, and every
    # subcommand's parser is built before any of them runs (`stereonav demo` prints its first line after it)
    from stereonav.constants import EXPORT_FORMATS as FORMATS
    from stereonav.methods import method_names

    EXPORTABLE = method_names(lambda m: m.exportable)

    p.add_argument("--method", required=True, choices=EXPORTABLE, help="the checkpoint's method")
    p.add_argument("--checkpoint", default=None, help="the checkpoint (default for snn and gt-grid: the shipped one)")
    p.add_argument("--format", choices=FORMATS, default="onnx", help="export format")
    p.add_argument("--out", type=Path, required=True, help="export directory to create (never overwritten)")
    p.add_argument("--scene", default="apartment_0", help="scene whose first fixed episode gives the parity frames")
    p.add_argument("--parity-frames", type=int, default=8,
                   help="rendered frames on which the export must match PyTorch (0: skip the check)")


def parity_frames(model, method: str, scene: str, n: int) -> list[dict]:
    """``n`` observations of ``scene``'s first fixed episode, the expert driving, as batch-1 tensors."""
    import numpy as np
    import torch

    from stereonav import constants as K
    from stereonav.envs import PointNavEnv
    from stereonav.envs.episodes import load_episodes
    from stereonav.expert import ExpertAgent
    from stereonav.geometry.frames import goal_in_robot_frame
    from stereonav.methods import get_method

    cfg = model.config
    guided = getattr(cfg, "guidance", "none") == "waypoint"
    with_voxels = K.VOXELS in get_method(method).observes
    env = PointNavEnv(scene, camera=cfg.camera, with_voxels=with_voxels, max_steps=10 * n)
    frames: list[dict[str, torch.Tensor]] = []
    try:
        episode = load_episodes(scene)[0]
        obs, info = env.reset(options={"episode": episode})
        expert = ExpertAgent()
        expert.reset({**info, "occupancy_map": env.occupancy_map})
        while len(frames) < n:
            batch = {k: torch.from_numpy(np.ascontiguousarray(v))[None] for k, v in obs.items()
                     if k in (K.LEFT, K.RIGHT, K.VOXELS, K.GOAL)}
            action = expert.act(obs, info)
            if guided:  # the point the expert steered to: the waypoint as in training
                batch[K.WAYPOINT] = torch.from_numpy(goal_in_robot_frame(info["pose"], expert.target))[None]
            frames.append(batch)
            obs, _, terminated, truncated, info = env.step(action)
            if terminated or truncated:
                break
    finally:
        env.close()
    return frames


def run(args: argparse.Namespace) -> int:
    from stereonav.pipeline.agents import shipped_checkpoint
    from stereonav.policy.checkpoint import load_checkpoint
    from stereonav.policy.export import export_onnx

    path = Path(args.checkpoint) if args.checkpoint else shipped_checkpoint(args.method)
    model, _config, _extra = load_checkpoint(path, expected_method=args.method)
    frames = None
    if args.parity_frames > 0:
        def frames():
            return parity_frames(model, args.method, args.scene, args.parity_frames)
    print(f"stereonav export: tracing {args.method} from {path} (tens of seconds) ...", flush=True)
    meta = export_onnx(model, args.method, args.out, parity_batches=frames)
    if "parity" in meta:
        p = meta["parity"]
        print(f"parity on {p['frames']} rendered frames: max |Δ h_o| {p['max_abs_h_o']:.2e}, "
              f"max |Δ voxels| {p['max_abs_voxels']:.2e}, max |Δ action| {p['max_abs_action']:.2e}, "
              f"{p['actions_equal']}/{p['frames']} actions equal")
    print(f"wrote {args.out}/: perceive.onnx, decide.onnx, export.json")
    print(json.dumps({"method": meta["method"], "perceive": meta["perceive"], "decide": meta["decide"]}))
    return 0
