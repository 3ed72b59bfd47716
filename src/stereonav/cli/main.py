"""``stereonav`` — the one console script. Subcommands are imported lazily so ``--help`` is quick."""

from __future__ import annotations

import argparse
import copy
import importlib
import os
import sys

# name -> (module under stereonav.cli, one-line help)
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "scenes": ("scenes", "list the named scenes: name, split, style, size, rooms"),
    "render": ("render", "render a stereo pair, depth, voxels and the top-down map of a scene as PNGs"),
    "collect": ("collect", "collect expert demonstrations (or a DAgger round) into a dataset directory"),
    "dataset": ("dataset", "inspect, validate or merge demonstration datasets"),
    "train": ("train", "train a method on a dataset (modular for snn)"),
    "eval": ("eval", "evaluate a method on the fixed episodes of some scenes"),
    "reproduce": ("reproduce", "collect → train every method → eval → report"),
    "bench": ("bench", "run the performance benchmarks"),
    "perception": ("perception", "score a perception's voxels (an snn checkpoint, SGBM, or a depth baseline's depth) against a dataset's ground truth"),
    "export": ("export", "export a trained agent's network to ONNX (checked against PyTorch on rendered frames)"),
    "report": ("report", "the tables and figures of a directory of evaluations (episodes.jsonl files)"),
    "middlebury": ("middlebury", "SGBM on the real Middlebury Motorcycle pair: disparity errors and voxel IoU"),
    "drive": ("drive", "a trained agent drives through a folder of real rectified stereo pairs (+ odometry): its actions"),
    "demo": ("demo", "a shipped model (SNN, or --method gt-grid) drives a few novel-scene episodes"),
}


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Every subcommand's --help: each option's default once, and only where it says something.

    argparse's ArgumentDefaultsHelpFormatter appends ``(default: …)`` to every option, so a help
    text that names its default got a second one (``the preset's) (default: None)``) and a flag
    got its internal value (``--no-progress … (default: True)``, which reads backwards).
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        default = action.default
        if ("default" in text.lower()  # the text says it, in words
                or action.nargs == 0  # a flag: its default is "not given"
                or default is None or default is argparse.SUPPRESS or isinstance(default, bool)
                or (isinstance(default, (list, tuple)) and not default)
                or (not action.option_strings and action.nargs not in (argparse.OPTIONAL, argparse.ZERO_OR_MORE))):
            return text
        return text + " (default: %(default)s)"

    def _expand_help(self, action: argparse.Action) -> str:
        if isinstance(action.default, (list, tuple)):  # as typed on the command line, not a Python list
            action = copy.copy(action)
            action.default = " ".join(map(str, action.default))
        return super()._expand_help(action)



def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="stereonav",
        description="StereoNavNet: learned PointNav from a stereo camera with auxiliary occupancy voxels.",
        formatter_class=HelpFormatter,
    )
    from stereonav import __version__

    parser.add_argument("--version", action="version", version=f"stereonav {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_, description=help_, formatter_class=HelpFormatter)
        mod = importlib.import_module(f"stereonav.cli.{module}")
        mod.configure(p)
        p.set_defaults(_module=mod)
    return parser


def passive_openmp() -> None:
    """Let idle OpenMP threads sleep rather than spin (``OMP_WAIT_POLICY=PASSIVE``), unless the
    user chose a policy.

    libgomp's threads spin between parallel regions. With another busy process on the cores, a
    spinning thread holds a core the others need, and batch-1 inference, a long chain of small
    parallel regions, slowed down several-fold (README, "Troubleshooting"). libgomp reads the
    variable once, when torch loads it, so this runs before any subcommand imports torch.
    """
    os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")


def main(argv: list[str] | None = None) -> int:
    if argv is None:  # the console command, not a call from Python: the process is ours to re-execute
        from stereonav.cli.allocator import reexec_under_jemalloc

        reexec_under_jemalloc()
    passive_openmp()
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    from stereonav.errors import StereoNavError

    try:
        return int(args._module.run(args) or 0)
    except StereoNavError as exc:
        print(f"stereonav {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        print(f"stereonav {args.command}: interrupted", file=sys.stderr)
        return 128 + getattr(exc, "signum", 2)  # the shell's convention: 130 for Ctrl-C, 143 for SIGTERM
    except BrokenPipeError:  # the reader left (`stereonav scenes | head`): stop quietly, as a shell tool does
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # the exit's flush must not fail again
        return 128 + 13  # SIGPIPE's status


if __name__ == "__main__":
    sys.exit(main())
