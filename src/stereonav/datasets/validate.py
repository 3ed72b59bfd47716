"""``stereonav dataset validate`` and ``info``: check every file of a dataset, summarise it.

Validation names the file and the episode of each problem, so a truncated or corrupt file can be
deleted and re-collected with ``stereonav collect --resume``.
"""

from __future__ import annotations

import json
from collections import Counter, defaultdict
from dataclasses import asdict, dataclass, field
from pathlib import Path

import h5py
import numpy as np

from stereonav import constants as K
from stereonav.datasets import schema as S
from stereonav.datasets.reader import _attr_str, episode_files, read_meta, temporary_files
from stereonav.errors import DatasetError

REQUIRED_META = ("format", "format_version", "camera", "grid", "control_period", "scenes", "robot")
ACTION_TOLERANCE = 1e-5


@dataclass
class Problem:
    file: str
    """Path of the offending file, relative to the dataset root."""
    episode: str | None
    """The episode key (``scene/id``) the file holds, when it could be told."""
    message: str

    def __str__(self) -> str:
        ep = f" (episode {self.episode})" if self.episode else ""
        return f"{self.file}{ep}: {self.message}"


@dataclass
class ValidationReport:
    root: str
    episodes: int = 0
    frames: int = 0
    errors: list[Problem] = field(default_factory=list)
    warnings: list[Problem] = field(default_factory=list)
    requested: int | None = None
    """Episodes meta.json says were asked for (None: a dataset from before that was recorded)."""
    missing: list[str] = field(default_factory=list)
    """Requested episodes with no file (an interrupted collection; ``collect --resume`` writes them)."""

    @property
    def ok(self) -> bool:
        return not self.errors

    def to_dict(self) -> dict:
        return {
            "root": self.root,
            "ok": self.ok,
            "episodes": self.episodes,
            "frames": self.frames,
            "requested": self.requested,
            "missing": self.missing,
            "errors": [asdict(p) for p in self.errors],
            "warnings": [asdict(p) for p in self.warnings],
        }


def _check_episode(path: Path, rel: str, meta: dict, full: bool) -> tuple[str | None, int, list[str], dict]:
    """(episode key or None, frames, problems, attrs) for one episode file."""
    parsed = S.parse_episode_filename(path.name)
    key = S.episode_key(*parsed) if parsed else None
    problems: list[str] = []
    try:
        f = h5py.File(path, "r", rdcc_nbytes=0)
    except OSError as exc:
        return key, 0, [f"cannot open: truncated or corrupt HDF5 file ({exc})"], {}
    with f:
        try:
            attrs = {k: (_attr_str(v) if isinstance(v, (bytes, str)) else v) for k, v in f.attrs.items()}
        except OSError as exc:
            return key, 0, [f"cannot read attributes ({exc})"], {}
        missing = [a for a in S.EPISODE_ATTRS if a not in attrs]
        if missing:
            return key, 0, [f"missing attributes: {', '.join(missing)}"], attrs
        key = S.episode_key(attrs["scene"], attrs["episode_id"])
        if parsed and (attrs["scene"], attrs["episode_id"]) != parsed:
            problems.append(f"file name says {S.episode_key(*parsed)} but the attributes say {key}")
        if int(attrs["format_version"]) != S.FORMAT_VERSION:
            problems.append(f"format_version {attrs['format_version']}, expected {S.FORMAT_VERSION}")
        if attrs["scene"] not in meta.get("scenes", []):
            problems.append(f"scene {attrs['scene']!r} is not among the dataset's scenes")
        if attrs["episode_id"] != S.episode_id(int(attrs["episode_index"])):
            problems.append(f"episode_id {attrs['episode_id']!r} does not encode episode_index {attrs['episode_index']}")
        expected_split = S.split_of(attrs["scene"], int(attrs["episode_index"]))
        if attrs["split"] != expected_split:
            problems.append(f"split {attrs['split']!r}, the split rule gives {expected_split!r}")
        n = int(attrs["num_frames"])
        if n <= 0:
            problems.append(f"num_frames is {n}")
        w, h = meta["camera"]["width"], meta["camera"]["height"]
        g = int(meta["grid"]["n"])
        shapes = {
            K.LEFT: (n, h, w, 3),
            K.RIGHT: (n, h, w, 3),
            K.DEPTH: (n, h, w),
            K.VOXELS: (n, g**3 // 8),
            K.GOAL: (n, 3),
            K.ACTION: (n, 2),
            K.POSE: (n, 3),
            K.ODOMETRY: (n, 3),
            S.STEP: (n,),
        }
        stored = S.dataset_frame_keys(meta)
        # the modality's datasets must be there; odometry may also be in episodes that a --resume
        # added to a dataset made before it was stored
        expected = {k: shapes[k] for k in S.FRAME_KEYS if k in stored or (k == K.ODOMETRY and k in f)}
        for name in (*S.IMAGE_KEYS, K.DEPTH):
            if name in f and name not in stored:
                problems.append(f"holds {name!r}, which this {S.dataset_modality(meta)!r} dataset does not store")
        for name, shape in expected.items():
            if name not in f:
                problems.append(f"dataset {name!r} is missing")
                continue
            ds = f[name]
            if ds.shape != shape:
                problems.append(f"dataset {name!r} has shape {ds.shape}, expected {shape}")
            if ds.dtype != S.STORED_DTYPES[name]:
                problems.append(f"dataset {name!r} has dtype {ds.dtype}, expected {np.dtype(S.STORED_DTYPES[name])}")
        if problems:
            return key, n, problems, attrs
        try:
            goal, action, pose, step = (f[k][()] for k in (K.GOAL, K.ACTION, K.POSE, S.STEP))
            small = [(K.GOAL, goal), (K.ACTION, action), (K.POSE, pose)]
            if K.ODOMETRY in expected:
                small.append((K.ODOMETRY, f[K.ODOMETRY][()]))
            for name, arr in small:
                if not np.all(np.isfinite(arr)):
                    bad = int(np.flatnonzero(~np.all(np.isfinite(arr.reshape(n, -1)), axis=1))[0])
                    problems.append(f"{name} has non-finite values (first at step {bad})")
            robot = meta["robot"]
            lo = np.array([0.0, -robot["w_max"]]) - ACTION_TOLERANCE
            hi = np.array([robot["v_max"], robot["w_max"]]) + ACTION_TOLERANCE
            outside = np.flatnonzero(np.any((action < lo) | (action > hi), axis=1))
            if outside.size:
                t = int(outside[0])
                problems.append(f"action {action[t].tolist()} at step {t} is outside the robot's limits {lo.tolist()}..{hi.tolist()}")
            if np.any(goal[:, 0] < 0) or np.any(np.abs(goal[:, 1] ** 2 + goal[:, 2] ** 2 - 1.0) > 1e-3):
                problems.append("goal is not (d ≥ 0, cos θ, sin θ)")
            if not np.array_equal(step, np.arange(n)):
                problems.append("step is not 0..T-1")
            if full:  # decompress every chunk: catches corruption inside the file
                for name in (k for k in (K.LEFT, K.RIGHT, K.DEPTH, K.VOXELS) if k in expected):
                    ds = f[name]
                    for t in range(n):
                        ds[t]
        except OSError as exc:
            problems.append(f"corrupt data, cannot be read ({exc})")
        return key, n, problems, attrs


def requested_keys(meta: dict) -> set[str] | None:
    """The episode keys meta.json says were asked for; None when it does not say (older datasets)."""
    spans = meta.get(S.REQUESTED_FIELD)
    if not isinstance(spans, dict):
        return None
    return {S.episode_key(scene, S.episode_id(i)) for scene, rs in spans.items() for lo, hi in rs
            for i in range(int(lo), int(hi))}


def _examples(keys, n: int = 3) -> str:
    keys = sorted(keys)
    return ", ".join(keys[:n]) + (", …" if len(keys) > n else "")


def validate_dataset(root: Path, full: bool = True, allow_partial: bool = False) -> ValidationReport:
    """Check meta, every episode file, id uniqueness, the split listing and that every requested
    episode is there (missing ones are errors unless ``allow_partial``). Never raises on bad data."""
    root = Path(root)
    report = ValidationReport(root=str(root))
    try:
        meta = read_meta(root)
    except DatasetError as exc:
        report.errors.append(Problem(S.META_FILE, None, str(exc)))
        return report
    missing = [k for k in REQUIRED_META if k not in meta]
    if missing:
        report.errors.append(Problem(S.META_FILE, None, f"missing fields: {', '.join(missing)}"))
        return report
    unknown = [k for k in S.dataset_frame_keys(meta) if k not in S.FRAME_KEYS]
    if S.dataset_modality(meta) not in S.MODALITIES or unknown:
        report.errors.append(Problem(S.META_FILE, None, f"modality {S.dataset_modality(meta)!r} with frame keys "
                                     f"{list(S.dataset_frame_keys(meta))}: this stereonav knows the modalities "
                                     f"{', '.join(S.MODALITIES)} and the frame keys {', '.join(S.FRAME_KEYS)}"))
        return report
    for tmp in temporary_files(root):
        report.warnings.append(
            Problem(str(tmp.relative_to(root)), None, "temporary file of an unfinished episode (ignored; --resume removes it)")
        )
    seen: dict[str, str] = {}
    splits: dict[str, str] = {}
    file_keys: set[str] = set()  # episodes that have a file, readable or not
    for path in episode_files(root):
        rel = str(path.relative_to(root))
        key, n, problems, attrs = _check_episode(path, rel, meta, full)
        if key is not None:
            file_keys.add(key)
        for msg in problems:
            report.errors.append(Problem(rel, key, msg))
        if key is not None and attrs:
            if key in seen:
                report.errors.append(Problem(rel, key, f"duplicate episode id (also in {seen[key]})"))
            seen[key] = rel
            if "split" in attrs:
                splits[key] = attrs["split"]
        if not problems:
            report.episodes += 1
            report.frames += n
    if not episode_files(root):
        report.errors.append(Problem(S.EPISODES_DIR, None, "no episodes"))
    wanted = requested_keys(meta)
    if wanted is None:
        report.warnings.append(Problem(S.META_FILE, None, "records no requested episode set (a dataset from before "
                                       "stereonav kept one): whether episodes are missing is not checked"))
    else:
        report.requested = len(wanted)
        report.missing = sorted(wanted - file_keys)
        if report.missing:
            msg = (f"{len(report.missing)} of the {len(wanted)} requested episodes are missing "
                   f"(e.g. {_examples(report.missing)}): an interrupted collection; collect --resume writes them")
            (report.warnings if allow_partial else report.errors).append(Problem(S.EPISODES_DIR, None, msg))
    split_path = root / S.SPLIT_FILE
    if split_path.is_file():
        try:
            listed = json.loads(split_path.read_text())
            for split in (K.TRAIN, K.VAL):
                for key in listed.get(split, []):
                    if key not in file_keys:
                        report.errors.append(Problem(S.SPLIT_FILE, key, f"lists {split} episode {key}, which has no file"))
                    elif key in splits and splits[key] != split:
                        report.errors.append(Problem(S.SPLIT_FILE, key, f"lists {key} as {split}, its file says {splits[key]}"))
            unlisted = sorted(set(splits) - set(listed.get(K.TRAIN, [])) - set(listed.get(K.VAL, [])))
            if unlisted:
                report.warnings.append(
                    Problem(S.SPLIT_FILE, None, f"{len(unlisted)} episodes not listed (e.g. {unlisted[0]}); run collect --resume to refresh")
                )
        except (OSError, json.JSONDecodeError, AttributeError) as exc:
            report.errors.append(Problem(S.SPLIT_FILE, None, f"unreadable ({exc})"))
    else:
        report.warnings.append(Problem(S.SPLIT_FILE, None, "missing (the split is still in each episode file)"))
    return report


def _bad_keys(bad: list[dict]) -> set[str]:
    """Keys of the unreadable files, told by their names (they are there, only damaged)."""
    keys = set()
    for b in bad:
        parsed = S.parse_episode_filename(Path(b["file"]).name)
        if parsed:
            keys.add(S.episode_key(*parsed))
    return keys


def dataset_info(root: Path) -> dict:
    """Counts per scene and split against those requested, resolution, size on disk, bytes per frame,
    and the files that cannot be read (reads attributes only)."""

    from stereonav.datasets.reader import read_episode_info

    root = Path(root)
    meta = read_meta(root)
    infos, bad = [], []
    for path in episode_files(root):  # one unreadable file is reported, not a reason to show nothing
        try:
            infos.append(read_episode_info(path))
        except DatasetError as exc:
            bad.append({"file": str(path.relative_to(root)), "error": str(exc)})
    infos.sort(key=lambda e: (e.scene, e.index))
    wanted = requested_keys(meta)
    per_scene: dict[str, dict[str, int]] = defaultdict(lambda: Counter())
    per_split: dict[str, dict[str, int]] = {K.TRAIN: Counter(), K.VAL: Counter()}
    for e in infos:
        per_scene[e.scene]["episodes"] += 1
        per_scene[e.scene]["frames"] += e.num_frames
        per_scene[e.scene][f"{e.split}_episodes"] += 1
        per_split.setdefault(e.split, Counter())
        per_split[e.split]["episodes"] += 1
        per_split[e.split]["frames"] += e.num_frames
    episode_bytes = sum(e.path.stat().st_size for e in infos)
    total_bytes = sum(p.stat().st_size for p in root.rglob("*") if p.is_file())
    frames = sum(e.num_frames for e in infos)
    return {
        "root": str(root),
        "format_version": meta["format_version"],
        "modality": S.dataset_modality(meta),
        "frame_keys": list(S.dataset_frame_keys(meta)),
        "resolution": meta.get("resolution", [meta["camera"]["width"], meta["camera"]["height"]]),
        "grid_n": meta["grid"]["n"],
        "control_period": meta["control_period"],
        "scenes": meta["scenes"],
        "episodes": len(infos),
        "frames": frames,
        "requested": None if wanted is None else len(wanted),
        "requested_per_scene": None if wanted is None else dict(sorted(Counter(k.split("/")[0] for k in wanted).items())),
        "missing": None if wanted is None else len(wanted - {e.key for e in infos} - _bad_keys(bad)),
        "bad_files": bad,
        "per_scene": {s: dict(c) for s, c in sorted(per_scene.items())},
        "per_split": {s: dict(c) for s, c in per_split.items()},
        "size_bytes": total_bytes,
        "bytes_per_frame": (episode_bytes / frames) if frames else None,
        "temporary_files": len(temporary_files(root)),
    }
