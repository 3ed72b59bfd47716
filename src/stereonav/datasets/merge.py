"""Merging demonstration datasets: ``stereonav dataset merge SRC [SRC ...] --out DST``.

The merged dataset holds every finished episode of every source, under its own name; the
train/validation split comes with each episode (its ``split`` attribute, :func:`schema.split_of`),
so merging never moves an episode between splits. Episode files are hard-linked when the sources
are on the same file system as ``DST`` (no copy, no extra disk) and copied otherwise.

The sources must agree on everything a reader interprets an episode with: format, modality,
frame keys, camera, grid and robot. Two sources may hold the same scene only with disjoint
episode ids. ``DST`` is built under a temporary name and renamed when whole, so an interrupted
merge leaves no half-dataset behind; ``derived/`` caches are not carried (readers rebuild them).
"""

from __future__ import annotations

import datetime as _dt
import os
import shutil
from collections.abc import Sequence
from pathlib import Path

from stereonav import constants as K
from stereonav.datasets import schema as S
from stereonav.datasets.reader import DatasetError, EpisodeInfo, read_meta, scan_episodes
from stereonav.datasets.writer import write_meta, write_split

MUST_AGREE = ("modality", "frame_keys", "camera", "grid", "robot", "control_period", "depth_scale")
"""meta.json fields every source must share: they fix how an episode's arrays are read."""


def _merge_requested(metas: list[dict]) -> dict[str, list[list[int]]] | None:
    """The union of the sources' ``requested`` ranges per scene; None when a source lacks them."""
    if any(S.REQUESTED_FIELD not in m for m in metas):
        return None
    merged: dict[str, list[list[int]]] = {}
    for meta in metas:
        for scene, ranges in meta[S.REQUESTED_FIELD].items():
            merged.setdefault(scene, []).extend(ranges)
    return {scene: S.merge_ranges(ranges) for scene, ranges in merged.items()}


def _place(src: Path, dst: Path) -> None:
    try:
        os.link(src, dst)
    except OSError:  # another file system, or links not allowed: a copy
        shutil.copy2(src, dst)


def merge_datasets(source_dirs: Sequence[str | Path], out_dir: str | Path) -> dict:
    """Write the union of ``source_dirs`` to ``out_dir`` (which must not exist); returns counts.

    Raises :class:`DatasetError` naming the source and field when the sources disagree, and when
    two of them hold the same episode.
    """
    sources = [Path(s) for s in source_dirs]
    out = Path(out_dir)
    if len(sources) < 2:
        raise DatasetError("merge needs at least two source datasets")
    if len(set(s.resolve() for s in sources)) != len(sources):
        raise DatasetError("a source dataset is named twice")
    if out.exists():
        raise DatasetError(f"{out} already exists: merge writes a new dataset, choose another --out")
    metas = [read_meta(s) for s in sources]
    for src, meta in zip(sources[1:], metas[1:]):
        for field in MUST_AGREE:
            if meta.get(field) != metas[0].get(field):
                raise DatasetError(
                    f"{src}: meta.json field {field!r} is {meta.get(field)!r}, but {sources[0]} has "
                    f"{metas[0].get(field)!r}; only datasets collected alike can be merged"
                )

    files: dict[str, tuple[Path, EpisodeInfo]] = {}  # file name -> (source dataset, its episode)
    for src in sources:
        for info in scan_episodes(src):
            if info.path.name in files:
                raise DatasetError(
                    f"episode {info.path.name} is in both {files[info.path.name][0]} and {src}: sources must "
                    "hold disjoint episodes (collect the second with other scenes or episode ids)"
                )
            files[info.path.name] = (src, info)
    if not files:
        raise DatasetError(f"none of {', '.join(map(str, sources))} holds a finished episode")

    scenes = list(dict.fromkeys(s for m in metas for s in m.get("scenes", [])))
    meta = dict(metas[0])
    meta["created"] = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    meta["scenes"] = scenes
    meta["config"] = {"merged_from": [{"path": str(s.resolve()), "config": m.get("config")}
                                      for s, m in zip(sources, metas)]}
    requested = _merge_requested(metas)
    if requested is None:
        meta.pop(S.REQUESTED_FIELD, None)
    else:
        meta[S.REQUESTED_FIELD] = requested

    tmp = out.with_name(f".{out.name}.merging")
    if tmp.exists():
        shutil.rmtree(tmp)  # an earlier merge into the same --out that was interrupted
    try:
        write_meta(tmp, meta)
        keys: dict[str, list[str]] = {K.TRAIN: [], K.VAL: []}
        frames = 0
        for name, (_src, info) in sorted(files.items()):
            _place(info.path, tmp / S.EPISODES_DIR / name)
            keys.setdefault(info.split, []).append(info.key)
            frames += info.num_frames
        write_split(tmp, keys)
        os.replace(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return {"episodes": len(files), "frames": frames, "scenes": len(scenes),
            "train_episodes": len(keys[K.TRAIN]), "val_episodes": len(keys[K.VAL])}
