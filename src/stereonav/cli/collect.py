"""``stereonav collect``: expert demonstrations (or a DAgger round) from the seen scenes into a dataset directory."""

from __future__ import annotations

import argparse
import json
import sys


def configure(p: argparse.ArgumentParser) -> None:
    from stereonav.cli.options import add_camera_option, add_preset_option, add_set_option

    add_preset_option(p, "the size, camera, episodes per scene and step limit of the collection")
    add_set_option(p)
    p.add_argument("--scenes", nargs="+", default=["seen"],
                   help="'seen', 'extra:N' (N extra seen-style training scenes proc_apartment_0..N-1), "
                        "'dr:N' (N such scenes with randomised textures and tints, proc_dr_0..N-1) or "
                        "scene names (novel scenes are refused)")
    p.add_argument("--episodes-per-scene", type=int, default=None, metavar="N",
                   help="episodes 0..N-1 of every scene (default: the preset's)")
    p.add_argument("--out", required=True, help="dataset directory (created; with --resume, continued)")
    p.add_argument("--workers", type=int, default=2, metavar="K", help="worker processes, each with its own renderer")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="'local': a process pool of --workers (default); 'ray': one Ray task per episode, on a "
                        "local Ray instance of --workers CPUs or the cluster at --ray-address (pip install -e .[ray]; "
                        "docs/scale.md)")
    p.add_argument("--ray-address", default=None, metavar="auto|HOST:PORT",
                   help="--backend ray: connect to this running Ray cluster (its nodes must share --out)")
    p.add_argument("--resume", action="store_true", help="continue a dataset: write only the missing episode ids")
    p.add_argument("--resolution", type=int, nargs=2, default=None, metavar=("W", "H"),
                   help="image size (default: the preset's)")
    add_camera_option(p)
    p.add_argument("--seed", type=int, default=0, help="seed of the demonstration episodes (not the evaluation ones)")
    p.add_argument("--max-steps", type=int, default=None, help="step limit of an episode (default: the preset's)")
    p.add_argument("--control-period", type=float, default=0.2, help="seconds per control step")
    p.add_argument("--expert-controller", choices=("pursuit", "proportional"), default="pursuit",
                   help="the expert's controller: the pursuit follower with turn-in-place hysteresis (default) "
                        "or the memoryless proportional one (docs/expert.md)")
    p.add_argument("--dagger", metavar="CKPT", default=None,
                   help="a DAgger round on an existing dataset (implies --resume): the trained model CKPT drives, "
                        "the expert labels every visited state, every rollout is kept (episode ids "
                        "ROUND·1000 + i); then train on the dataset again (docs/expert.md)")
    p.add_argument("--dagger-round", type=int, default=1, metavar="R", help="the DAgger round, 1..99")
    p.add_argument("--modality", choices=("stereo", "grid"), default=None,
                   help="what each frame stores: 'stereo' (default for a new dataset: images, depth, voxels, ...) "
                        "or 'grid' (image-free and several times faster: voxels, goal, action, pose, odometry; "
                        "only gt-grid trains on it); with --resume / --dagger the dataset's own (docs/dataset.md)")
    p.add_argument("--store-depth", action="store_true", default=None,
                   help="--modality grid: store the depth images too")
    p.add_argument("--dart-noise", type=float, nargs=2, default=None, metavar=("SIGMA_V", "SIGMA_OMEGA"),
                   help="DART: execute the expert's (v, ω) plus Gaussian noise of these standard deviations "
                        "(m/s, rad/s), clipped to the robot's limits, and store the clean expert action as "
                        "the label; with --resume / --dagger the dataset's own (docs/dataset.md)")
    p.add_argument("--allow-novel", action="store_true", help="allow novel (held-out) scenes: breaks the protocol")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print one JSON summary on stdout and nothing else there")


def _dataset_settings(args: argparse.Namespace) -> dict:
    """modality / store_depth / dart_noise: the flags where given, else (--resume, --dagger) the dataset's."""
    from pathlib import Path

    from stereonav.datasets import schema as S
    from stereonav.pipeline.collect import LEGACY_CONFIG

    given = {"modality": args.modality, "store_depth": args.store_depth,
             "dart_noise": None if args.dart_noise is None else tuple(args.dart_noise)}
    old: dict = {}
    if (args.resume or args.dagger is not None) and (Path(args.out) / S.META_FILE).is_file():
        from stereonav.datasets.reader import read_meta

        old = {**LEGACY_CONFIG, **read_meta(Path(args.out)).get("config", {})}
    defaults = {"modality": S.STEREO, "store_depth": False, "dart_noise": None}
    out = {key: value if value is not None else old.get(key, defaults[key]) for key, value in given.items()}
    if out["dart_noise"] is not None:
        out["dart_noise"] = tuple(out["dart_noise"])
    return out


def run(args: argparse.Namespace) -> int:
    from stereonav.cli.options import resolve_camera, resolve_preset
    from stereonav.geometry.camera import CameraSpec
    from stereonav.pipeline.collect import CollectConfig, collect, resolve_scenes

    if args.ray_address is not None and args.backend != "ray":
        print("stereonav collect: error: --ray-address is for --backend ray", file=sys.stderr)
        return 2

    preset = resolve_preset(args.preset, args.set)
    scenes = resolve_scenes(args.scenes, allow_novel=args.allow_novel)
    inherited = _dataset_settings(args)
    try:
        camera = resolve_camera(preset, args.resolution, args.camera)
        config = CollectConfig(
            scenes=tuple(scenes),
            episodes_per_scene=(preset.data.episodes_per_scene if args.episodes_per_scene is None
                                else args.episodes_per_scene),
            resolution=camera.resolution,
            camera=camera if camera != CameraSpec(*camera.resolution) else None,
            seed=args.seed,
            max_steps=preset.data.max_steps if args.max_steps is None else args.max_steps,
            control_period=args.control_period,
            expert_controller=args.expert_controller,
            dagger_checkpoint=args.dagger,
            dagger_round=args.dagger_round,
            **inherited,
        )
    except ValueError as exc:  # a bad value (e.g. a negative --dart-noise): one line, nothing written
        print(f"stereonav collect: error: {exc}", file=sys.stderr)
        return 2
    result = collect(args.out, config, workers=args.workers, resume=args.resume or args.dagger is not None,
                     progress=not args.no_progress, backend=args.backend, ray_address=args.ray_address)
    summary = result.to_dict()
    if args.json:
        json.dump(summary, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print(
            f"collected {result.written} episodes ({result.frames} frames) in {result.seconds:.1f} s, "
            f"{result.frames_per_second:.1f} frames/s; {result.skipped_existing} already there"
            + (f", {result.removed_tmp} unfinished removed" if result.removed_tmp else "")
            + f" -> {args.out}"
        )
        if result.rollout_successes is not None:
            print(f"DAgger round {args.dagger_round}: the model reached the goal in {result.rollout_successes} "
                  f"of its {result.written} rollouts")
    return 0
