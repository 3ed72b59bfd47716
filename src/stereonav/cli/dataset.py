"""``stereonav dataset info|validate DIR [--json]``: summarise or check a demonstration dataset;
``stereonav dataset merge SRC SRC [...] --out DST``: one dataset from several (docs/dataset.md)."""

from __future__ import annotations

import argparse
import json
import sys


def configure(p: argparse.ArgumentParser) -> None:
    p.add_argument("action", choices=("info", "validate", "merge"),
                   help="info: counts and sizes; validate: check every file; merge: write the union of several "
                        "datasets to --out (episode files hard-linked where possible)")
    p.add_argument("dirs", nargs="+", metavar="DIR",
                   help="dataset directory (holds meta.json and episodes/); merge: two or more")
    p.add_argument("--out", default=None, help="merge: the new dataset's directory (must not exist)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout and nothing else there")
    p.add_argument(
        "--quick",
        action="store_true",
        help="validate: check structure and the small arrays only, without decompressing every image",
    )
    p.add_argument("--allow-partial", action="store_true",
                   help="validate: requested episodes that were never written (an interrupted collection) are a "
                        "warning, not a failure")


def _human_bytes(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB"):
        if n < 1024 or unit == "GB":
            return f"{n:.1f} {unit}" if unit != "B" else f"{int(n)} B"
        n /= 1024
    return f"{n:.1f} GB"


def _print_info(info: dict) -> None:
    w, h = info["resolution"]
    print(f"dataset {info['root']}  (format v{info['format_version']}, modality {info['modality']}: "
          f"{', '.join(info['frame_keys'])})")
    print(f"  resolution {w}x{h}, grid {info['grid_n']}³, control period {info['control_period']} s")
    of = f"/{info['requested']}" if info.get("requested") is not None else ""
    print(f"  {info['episodes']}{of} episodes, {info['frames']} frames"
          + (f"; {info['missing']} requested episodes missing (collect --resume writes them)" if info.get("missing") else ""))
    for split, c in info["per_split"].items():
        print(f"  {split:5s}: {c.get('episodes', 0)} episodes, {c.get('frames', 0)} frames")
    print("  per scene:")
    wanted = info.get("requested_per_scene") or {}
    for scene in sorted(set(info["per_scene"]) | set(wanted)):
        c = info["per_scene"].get(scene, {"episodes": 0, "frames": 0})
        of = f"/{wanted[scene]}" if scene in wanted else ""
        print(
            f"    {scene:24s} {str(c['episodes']) + of:>9s} episodes ({c.get('train_episodes', 0)} train / "
            f"{c.get('val_episodes', 0)} val), {c['frames']} frames"
        )
    bpf = info["bytes_per_frame"]
    print(f"  size on disk {_human_bytes(info['size_bytes'])}" + (f", {bpf / 1024:.1f} KB per frame" if bpf else ""))
    for b in info.get("bad_files", []):
        print(f"  BAD FILE {b['file']}: {b['error']} (not counted above; dataset validate checks it)")
    if info["temporary_files"]:
        print(f"  {info['temporary_files']} temporary files of unfinished episodes (collect --resume removes them)")


def _merge(args: argparse.Namespace) -> int:
    from stereonav.datasets.merge import merge_datasets
    from stereonav.datasets.reader import DatasetError

    if args.out is None:
        print("stereonav dataset merge: --out DST is required", file=sys.stderr)
        return 2
    try:
        counts = merge_datasets(args.dirs, args.out)
    except DatasetError as exc:
        print(f"stereonav dataset merge: {exc}", file=sys.stderr)
        return 2
    if args.json:
        json.dump({"out": args.out, **counts}, sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        print(f"{args.out}: {counts['episodes']} episodes ({counts['train_episodes']} train / "
              f"{counts['val_episodes']} val), {counts['frames']} frames, {counts['scenes']} scenes")
    return 0


def run(args: argparse.Namespace) -> int:
    from stereonav.datasets.validate import dataset_info, validate_dataset

    if args.action == "merge":
        return _merge(args)
    if len(args.dirs) != 1:
        print(f"stereonav dataset {args.action}: one DIR, got {len(args.dirs)}", file=sys.stderr)
        return 2
    args.dir = args.dirs[0]
    if args.action == "info":
        info = dataset_info(args.dir)
        if args.json:
            json.dump(info, sys.stdout, indent=1)
            sys.stdout.write("\n")
        else:
            _print_info(info)
        return 1 if info.get("bad_files") else 0
    report = validate_dataset(args.dir, full=not args.quick, allow_partial=args.allow_partial)
    if args.json:
        json.dump(report.to_dict(), sys.stdout, indent=1)
        sys.stdout.write("\n")
    else:
        for p in report.errors:
            print(f"ERROR   {p}")
        for p in report.warnings:
            print(f"warning {p}")
        verdict = "OK" if report.ok else f"INVALID ({len(report.errors)} problems)"
        of = f" of {report.requested} requested" if report.requested is not None else ""
        print(f"{args.dir}: {verdict}: {report.episodes} valid episodes{of}, {report.frames} frames")
    return 0 if report.ok else 1
