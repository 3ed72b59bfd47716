"""``stereonav eval``: a method on the fixed episodes of some scenes → episodes.jsonl + summary.json."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from stereonav.cli.options import key_value
from stereonav.constants import GUIDE_VOXELS, PLANNER_PERCEPTIONS
from stereonav.methods import get_method, method_names


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("--method", required=True, choices=method_names(), help="which agent to evaluate")
    p.add_argument("--checkpoint", default=None, help="model checkpoint (default for snn: the one shipped in the package)")
    p.add_argument("--perception", choices=PLANNER_PERCEPTIONS, default=None,
                   help="planner only: where its voxels come from (default gt): gt = ground-truth voxels, sgbm = "
                        "OpenCV SGBM on the stereo pair, snn = an SNN checkpoint's predicted grid (--checkpoint, "
                        "default the shipped one); recorded and reported as planner-<perception>")
    p.add_argument(
        "--scenes",
        nargs="+",
        default=["novel"],
        help="seen | novel | all | scene names | procedural:STYLE:SEED (N episodes sampled from the name); "
             "with --episode-set val also val (the 5 seen scenes and six procedural ones) or val-novel-look "
             "(those six layouts with the novel scenes' textures and meshes only) or val-novel-look-2 (six other "
             "layouts in that look, to check a recipe picked on the first)",
    )
    p.add_argument("--episode-set", choices=("test", "val"), default="test",
                   help="test: the fixed episodes (final numbers only); val: validation episodes from their own "
                        "seed stream, for choosing recipes (with --scenes val: the seen scenes and six procedural "
                        "ones; docs/policy.md)")
    from stereonav.cli.options import add_preset_option, add_set_option

    add_preset_option(p, "episodes per scene and the step limit")
    add_set_option(p)
    p.add_argument("--episodes-per-scene", type=int, default=None,
                   help="episodes per scene (the fixed ones, in order; default: the preset's)")
    p.add_argument("--out", required=True, type=Path, help="output directory (resumes if it holds episodes.jsonl)")
    p.add_argument("--resolution", nargs=2, type=int, default=None, metavar=("W", "H"),
                   help="camera resolution (default: the checkpoint's, else 336 188)")
    p.add_argument("--collisions", choices=("end", "continue"), default="end",
                   help="end: a collision ends the episode as a failure (the default; docs/conventions.md); continue: the "
                        "colliding step is refused and counted, the episode goes on (the robot may turn away)")
    p.add_argument("--max-steps", type=int, default=None, help="step limit of an episode (default: the preset's)")
    p.add_argument("--runtime", choices=("torch", "onnx", "openvino"), default="torch",
                   help="how a learned agent's network runs: torch, or ONNX Runtime / OpenVINO on an export "
                        "directory (`stereonav export`; a .pt checkpoint is exported first); needs "
                        "pip install -e .[onnx] (and .[openvino])")
    p.add_argument("--odometry-noise", nargs=2, type=float, default=None, metavar=("SIGMA_T", "SIGMA_R"),
                   help="wheel-odometry drift for the agents that map with odometry (planner, waypoint-guided "
                        "policies): σ_t metres per metre driven, σ_r radians per radian turned (default: exact)")
    p.add_argument("--guide-voxels", choices=GUIDE_VOXELS, default="own",
                   help="waypoint-guided learned agents: what the guide's map is built from; own = the agent's "
                        "predicted voxels (deployment, the default), ground-truth = the environment's (an oracle "
                        "ablation: the policy still reads its own perception, so the gap is what the perception "
                        "costs the guide; docs/models.md), sgbm = OpenCV SGBM on the same stereo pair (a hybrid), "
                        "agree = only the predicted voxels that SGBM also holds, agree-map = A* on the cells both the own "
                        "and an SGBM map hold, sgbm-fallback = the own map's path, "
                        "a second SGBM map's where the own map has none, strict-fallback = the same with a second "
                        "map of the agent's own voxels above 0.7 instead of SGBM's (no SGBM), sgbm-carve = the "
                        "agent's voxels less those SGBM's disparity sees through, sgbm-carve-fallback = that "
                        "carved map with sgbm-fallback's second map, sgbm-union-fallback = the carved voxels and "
                        "SGBM's in one map, with the same second map, sgbm-near-union-fallback = the same with SGBM's "
                        "voxels only in columns within 2 m")
    p.add_argument("--map-option", type=key_value, action="append", default=[], metavar="KEY=VALUE",
                   help="the planner, and waypoint-guided learned agents' guides: a field of the odometry-fused "
                        "map and A* over the defaults for the voxels mapped (e.g. occupancy_threshold=0.7, "
                        "miss_weight=1.0, max_range=2.5; docs/policy.md); repeatable")
    p.add_argument("--rerun", type=Path, default=None, metavar="FILE.rrd",
                   help="also log each step to a Rerun recording: images, voxels, map and path, goal, commands "
                        "(docs/rerun.md; needs pip install -e .[rerun])")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="'local': on this machine, in this process or in --workers processes (default); 'ray': one "
                        "Ray task per episode, on a local Ray instance of --workers CPUs or the cluster at "
                        "--ray-address; either way the records are appended here in order (pip install -e .[ray]; "
                        "docs/scale.md)")
    p.add_argument("--workers", type=int, default=None, metavar="K",
                   help="--backend local: worker processes, one torch thread each, for K cores (1 unless given: "
                        "the episodes run in this process); --backend ray: CPUs of the local Ray instance (2 unless "
                        "given). The records are the same for any K")
    p.add_argument("--ray-address", default=None, metavar="auto|HOST:PORT",
                   help="--backend ray: connect to this running Ray cluster")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object on stdout, nothing else")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from stereonav.cli.options import resolve_preset
    from stereonav.errors import StereoNavError
    from stereonav.evaluation.runner import evaluate, resolve_scenes
    from stereonav.evaluation.summary import format_summary, summarize
    from stereonav.pipeline.agents import make_agent

    preset = resolve_preset(args.preset, args.set)
    if args.workers is None:
        args.workers = 2 if args.backend == "ray" else 1
    if args.workers < 1:
        raise StereoNavError(f"--workers must be at least 1, got {args.workers}")
    if args.rerun is not None and (args.backend == "ray" or args.workers > 1):
        raise StereoNavError("--rerun records in this process: use it with --backend local and one worker")
    if args.backend == "ray":
        from stereonav.pipeline.ray_backend import import_ray

        import_ray()  # a missing Ray is said at once
    elif args.ray_address is not None:
        raise StereoNavError("--ray-address is for --backend ray")
    if args.rerun is not None:  # before the model loads: a missing SDK is said at once
        from stereonav.evaluation.rerun_log import import_rerun

        import_rerun()
    if args.episodes_per_scene is None:
        args.episodes_per_scene = preset.eval.episodes_per_scene
    if args.max_steps is None:
        args.max_steps = preset.eval.max_steps
    if args.episodes_per_scene < 1:
        raise StereoNavError("--episodes-per-scene must be at least 1")
    if args.max_steps < 1:
        raise StereoNavError("--max-steps must be at least 1")
    from stereonav.envs.episodes import VALIDATION_SCENE_SETS, validation_scenes

    if len(args.scenes) == 1 and args.scenes[0] in VALIDATION_SCENE_SETS:
        if args.episode_set != "val":
            raise StereoNavError(f"--scenes {args.scenes[0]} is a validation set: use it with --episode-set val")
        scenes = validation_scenes(args.scenes[0])
    else:
        scenes = resolve_scenes(args.scenes)
    from stereonav.geometry.camera import CameraSpec

    # make_agent's arguments: the agent is built from them here, and again by each Ray worker
    agent_args = dict(method=args.method, checkpoint=None if args.checkpoint is None else str(args.checkpoint),
                      camera=CameraSpec(*args.resolution) if args.resolution else None,
                      perception=args.perception,
                      odometry_noise=tuple(args.odometry_noise) if args.odometry_noise else None,
                      runtime=args.runtime, guide_voxels=args.guide_voxels,
                      map_options=dict(args.map_option) or None)
    agent = make_agent(**agent_args)
    camera = agent.camera or (CameraSpec(*args.resolution) if args.resolution else CameraSpec())
    if args.resolution and tuple(args.resolution) != camera.resolution:
        raise StereoNavError(f"--resolution {args.resolution[0]} {args.resolution[1]}: the {args.method} checkpoint "
                             f"was trained at {camera.width}x{camera.height}")
    spec = get_method(args.method)
    row = args.method
    if spec.perceptions:  # one report row per voxel source: planner-gt, planner-sgbm, ...
        row = f"{args.method}-{args.perception or spec.perceptions[0]}"
    hooks: dict = {}
    logger = None
    if args.rerun is not None:
        from stereonav.evaluation.rerun_log import RerunLogger, predicted_voxels

        logger = RerunLogger(args.rerun, grid=getattr(agent, "grid", None), baseline=camera.baseline)
        current: dict = {}

        def on_episode(env, ep):
            current["env"] = env
            logger.new_episode(f"{ep.scene} episode {ep.episode_id}")

        hooks = dict(
            on_episode=on_episode,
            on_step=lambda step, obs, info, traj: logger.sim_step(step, obs, info, current["env"],
                                                                  predicted_voxels(agent, obs)),
            on_action=lambda step, action: logger.command(action),
        )
    if args.backend == "ray" or args.workers > 1:
        from stereonav.evaluation.runner import eval_camera

        eval_camera(agent, row, camera, None)  # the check evaluate() makes, before any worker starts
    try:
        if args.backend == "ray":
            from stereonav.pipeline.eval_pool import evaluate_ray

            records = evaluate_ray(agent_args, row, scenes, args.episodes_per_scene, args.out, camera,
                                   workers=args.workers, address=args.ray_address,
                                   progress=not args.no_progress and not args.json,
                                   end_on_collision=args.collisions == "end", max_steps=args.max_steps,
                                   episode_set=args.episode_set)
        elif args.workers > 1:
            from stereonav.pipeline.eval_pool import evaluate_pool

            records = evaluate_pool(agent_args, row, scenes, args.episodes_per_scene, args.out, camera,
                                    workers=args.workers, progress=not args.no_progress and not args.json,
                                    end_on_collision=args.collisions == "end", max_steps=args.max_steps,
                                    episode_set=args.episode_set)
        else:
            records = evaluate(
                lambda: agent, row, scenes, args.episodes_per_scene, args.out, camera=camera,
                progress=not args.no_progress and not args.json,
                end_on_collision=args.collisions == "end", max_steps=args.max_steps, episode_set=args.episode_set,
                **hooks,
            )
    finally:
        if logger is not None:
            logger.close()
    records = [r for r in records if r["scene"] in scenes]
    summary = summarize(records)
    summary["method"] = row
    if spec.perceptions:
        summary["perception"] = args.perception or spec.perceptions[0]
    summary["checkpoint"] = str(args.checkpoint) if args.checkpoint else None
    summary["resolution"] = list(camera.resolution)
    summary["camera"] = camera.to_dict()
    summary["collisions"] = args.collisions
    summary["max_steps"] = args.max_steps
    summary["episode_set"] = args.episode_set
    summary["odometry_noise"] = list(args.odometry_noise) if args.odometry_noise else None
    summary["runtime"] = args.runtime
    summary["guide_voxels"] = args.guide_voxels
    summary["map_options"] = dict(args.map_option) or None
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    if args.json:
        json.dump(summary, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(format_summary(summary))
        print(f"\nwrote {args.out / 'episodes.jsonl'} and {args.out / 'summary.json'}"
              + (f" and {args.rerun} (rerun {args.rerun})" if args.rerun is not None else ""))
    return 0
