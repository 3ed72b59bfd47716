"""``stereonav train``: train one method on a demonstration dataset (the modular recipe for snn).

Multi-GPU / multi-node: ``torchrun --nproc_per_node N -m stereonav.cli.main train ...``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from stereonav.cli.options import key_value


def _stage_epochs(text: str) -> tuple[str, int]:
    name, sep, value = text.partition("=")
    if not sep or not value.strip().isdigit():
        raise argparse.ArgumentTypeError(f"expected STAGE=N (e.g. perception=3), got {text!r}")
    return name.strip(), int(value)


class _ModelOptionsHelp(argparse.Action):
    """``--model-options``: print the fields of the model config of ``--method`` (given before it) and exit."""

    def __init__(self, option_strings, dest, **kwargs):
        super().__init__(option_strings, dest, nargs=0, default=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        from stereonav.methods import learned_methods

        method = getattr(namespace, "method", None)
        print(model_options_text(method) if method else "\n\n".join(
            model_options_text(m) for m in learned_methods()))
        parser.exit()


def model_options_text(method: str, preset: str = "cpu", recipe: str | None = None) -> str:
    """The ``--model-option`` keys of ``method``: each field's default and docstring, then what the
    ``preset`` with ``recipe`` sets."""
    from stereonav.configs.fields import field_docs, format_field_docs
    from stereonav.configs.presets import get_preset
    from stereonav.configs.recipes import DEFAULT_RECIPE, apply_recipe
    from stereonav.methods import get_method, resolve

    target = get_method(method).config
    if target is None:  # learned methods all have one; the planner and the expert take no --model-option
        return f"--method {method} has no model config"
    cls = resolve(target)
    body = format_field_docs(field_docs(cls), skip=("camera", "grid", "stage"))
    recipe = recipe or DEFAULT_RECIPE
    sets = apply_recipe(get_preset(preset), method, recipe).model.options_for(method)
    sets_text = ", ".join(f"{k}={v!r}" for k, v in sets.items()) or "nothing"
    return (f"--model-option KEY=VALUE for --method {method} ({cls.__name__}; values are JSON where they parse):\n"
            f"{body}\n(the {preset} preset with the {recipe} recipe sets: {sets_text})")


def configure(p: argparse.ArgumentParser) -> None:
    from stereonav.configs.presets import PRESET_NAMES  # light: dataclasses only
    from stereonav.methods import learned_methods

    p.add_argument("--method", required=True, choices=learned_methods(), help="what to train")
    p.add_argument("--data", required=True, help="dataset directory (from `stereonav collect`)")
    from stereonav.configs.recipes import DEFAULT_RECIPE, RECIPE_NAMES

    p.add_argument("--preset", default="cpu", choices=PRESET_NAMES, help="epochs, batch size, resolution")
    p.add_argument("--recipe", default=DEFAULT_RECIPE, choices=RECIPE_NAMES,
                   help=f"the policy recipe on top of the preset (docs/policy.md): 'paper' = the paper's "
                        f"memoryless MSE policy with BatchNorm; default: {DEFAULT_RECIPE}")
    p.add_argument("--out", required=True, help="run directory (checkpoints, logs, curves, model.pt)")
    p.add_argument("--resume", action="store_true", help="continue the run in --out exactly where it stopped")
    p.add_argument("--no-modular", dest="modular", action="store_false",
                   help="snn ablation: only the joint stage, from scratch")
    from stereonav.geometry.grid import POLICY_GRID_SIZES

    p.add_argument("--grid", type=int, default=64, choices=POLICY_GRID_SIZES,
                   help="grid-size ablation (snn, gt-grid): the policy on grids of this size")
    p.add_argument("--epochs", type=_stage_epochs, action="append", default=[], metavar="STAGE=N",
                   help="override a stage's epoch count (perception, policy, joint, depth); repeatable")
    p.add_argument("--batch-size", type=int, default=None, help="global batch size (default: the preset's)")
    p.add_argument("--lr", type=float, default=None, help="Adam learning rate (default: the preset's)")
    p.add_argument("--weight-decay", type=float, default=None, help="Adam weight decay (default: the preset's)")
    p.add_argument("--lr-schedule", choices=("constant", "cosine"), default=None,
                   help="learning-rate schedule within each stage (default: the preset's)")
    p.add_argument("--bn-recalibration", type=int, default=None, metavar="N",
                   help="after every epoch, re-estimate BatchNorm statistics over N training samples "
                        "(0 = off; default: the preset's)")
    p.add_argument("--frame-stride", type=int, default=None, metavar="K",
                   help="train on every K-th frame, rotating each epoch (default: the preset's)")
    p.add_argument("--amp", action=argparse.BooleanOptionalAction, default=None,
                   help="bf16 autocast (default: the preset's choice)")
    p.add_argument("--seed", type=int, default=None, help="seed (default: the preset's)")
    p.add_argument("--seeds", type=int, nargs="+", default=None, metavar="S",
                   help="train one run per seed, into OUT/seed_S each (the spread over training seeds; "
                        "scripts/policy_levers.py also evaluates them in closed loop)")
    p.add_argument("--threads", type=int, default=None,
                   help="torch intra-op threads (default: one per core; 1 is faster on a busy shared machine)")
    p.add_argument("--num-workers", type=int, default=None, help="DataLoader workers (default: the preset's)")
    p.add_argument("--model-option", type=key_value, action="append", default=[], metavar="KEY=VALUE",
                   help="a field of the method's model config (e.g. resnet_weights=/path/r18.pth); repeatable; "
                        "--model-options lists them")
    p.add_argument("--model-options", action=_ModelOptionsHelp,
                   help="list the model-config fields of --method (put it after --method), with their defaults "
                        "and what the cpu preset sets, and exit")
    p.add_argument("--resnet-weights", type=Path, default=None, metavar="PATH",
                   help="resnet: a local torchvision ImageNet ResNet-18 state dict (none can be downloaded "
                        "here); the same as --model-option resnet_weights=PATH")
    p.add_argument("--init-from", type=Path, default=None, metavar="CKPT",
                   help="start from the weights of a checkpoint of the same method (e.g. the shipped SNN's "
                        "perception, then train only its policy: --epochs perception=0 joint=0)")
    p.add_argument("--init-modules", nargs="+", default=None, metavar="PREFIX",
                   help="with --init-from: copy only the parameters under these module names (e.g. "
                        "perception); default: every parameter whose name and shape match")
    from stereonav.cli.options import add_set_option

    add_set_option(p)
    p.add_argument("--device", default="auto", choices=("auto", "cpu", "cuda"), help="where to train")
    p.add_argument("--stop-after", type=int, default=None, metavar="N",
                   help="stop after N epochs in this invocation (resumable with --resume)")
    p.add_argument("--no-progress", dest="progress", action="store_false", help="no progress bar")


def resolve_preset(args: argparse.Namespace):
    """The preset with the command line's overrides applied (what config.json records)."""
    from stereonav.configs import get_preset
    from stereonav.cpu import EMULATED_BF16, bf16_emulated_in_training

    preset = get_preset(args.preset)
    train: dict = {}
    fields = {"perception": "perception_epochs", "policy": "policy_epochs", "joint": "joint_epochs",
              "depth": "depth_epochs"}
    for stage, n in args.epochs:
        if stage not in fields:
            raise SystemExit(f"stereonav train: --epochs: unknown stage {stage!r} (choose {', '.join(fields)})")
        train[fields[stage]] = n
        if stage == "depth":
            train["stereo_depth_epochs"] = n  # the command line wins over the preset's stereo-depth value
    for arg, name in (("batch_size", "batch_size"), ("amp", "amp"), ("seed", "seed"),
                      ("num_workers", "num_workers"), ("threads", "num_threads"),
                      ("frame_stride", "frame_stride"), ("lr", "lr"), ("weight_decay", "weight_decay"),
                      ("lr_schedule", "lr_schedule"), ("bn_recalibration", "bn_recalibration_samples")):
        if getattr(args, arg) is not None:
            train[name] = getattr(args, arg)
    if not args.progress:
        train["progress"] = False
    if args.amp is None and preset.train.amp and bf16_emulated_in_training(args.device):
        train["amp"] = False
        print(f"stereonav train: bf16 off: {EMULATED_BF16}; --amp forces it", file=sys.stderr)
    options = dict(args.model_option)
    if args.resnet_weights is not None:
        if args.method != "resnet":
            raise SystemExit(f"stereonav train: --resnet-weights is for --method resnet, not {args.method!r}")
        if not args.resnet_weights.is_file():
            raise SystemExit(f"stereonav train: --resnet-weights: no such file {args.resnet_weights}")
        options["resnet_weights"] = str(args.resnet_weights.resolve())
    from stereonav.configs.recipes import apply_recipe

    preset = apply_recipe(preset, args.method, args.recipe, train_overrides=train, model_overrides=options)
    from stereonav.configs.presets import apply_overrides

    try:
        return apply_overrides(preset, args.set)
    except ValueError as exc:
        raise SystemExit(f"stereonav train: error: --set: {exc}") from None


def run(args: argparse.Namespace) -> int:
    from pathlib import Path

    from stereonav.train.run import train_method

    preset = resolve_preset(args)
    try:
        from stereonav.train.stages import plan_stages

        plan_stages(args.method, preset.train, modular=args.modular, grid_n=args.grid)  # flag conflicts, early
    except ValueError as exc:
        print(f"stereonav train: error: {exc}", file=sys.stderr)
        return 2
    if args.seeds is not None and args.seed is not None:
        print("stereonav train: error: give --seed or --seeds, not both", file=sys.stderr)
        return 2
    if args.init_modules is not None and args.init_from is None:
        print("stereonav train: error: --init-modules needs --init-from", file=sys.stderr)
        return 2
    if args.init_from is not None and not args.init_from.is_file():
        print(f"stereonav train: error: --init-from: no such checkpoint {args.init_from}", file=sys.stderr)
        return 2
    seeds = args.seeds if args.seeds is not None else [None]
    if len(set(seeds)) != len(seeds):
        print(f"stereonav train: error: --seeds repeats a seed: {seeds}", file=sys.stderr)
        return 2
    for seed in seeds:
        run_preset = preset if seed is None else preset.replace(train={"seed": seed})
        out = Path(args.out) if seed is None else Path(args.out) / f"seed_{seed}"
        summary = train_method(
            method=args.method,
            data=Path(args.data),
            out=out,
            preset=run_preset,
            modular=args.modular,
            grid_n=args.grid,
            resume=args.resume,
            device=None if args.device == "auto" else args.device,
            stop_after_epochs=args.stop_after,
            init_from=args.init_from,
            init_modules=args.init_modules,
        )
        if summary.get("is_main", True):
            state = "finished" if summary["finished"] else "stopped (continue with --resume)"
            print(f"stereonav train: {args.method} {state}: {len(summary['history'])} epochs; run directory {out}")
            if summary["finished"]:
                print(f"stereonav train: model for `stereonav eval`: {summary['model']}")
    return 0
