"""The on-disk layout of a demonstration dataset (format version 1). docs/dataset.md is the long form.

A dataset is a directory::

    DIR/
      meta.json                      format version, camera, grid, robot, scenes, creation config
      split.json                     {"train": [keys], "val": [keys]}: a listing, derived from the episodes
      episodes/<scene>__<id>.h5      one HDF5 file per episode, written atomically (tmp name, then rename)
      episodes/.<scene>__<id>.h5.tmp an episode being written (ignored by readers, removed by --resume)

An episode's *key* is ``"<scene>/<id>"``; ``id`` is the zero-padded episode index (``"00007"``).

Each episode file holds ``T`` control steps. Frame ``t`` is the observation at step ``t`` and the
expert action taken from it (the action that leads to frame ``t + 1``):

=============  ================  ===========  =========================================================
dataset        shape             dtype        encoding
=============  ================  ===========  =========================================================
left, right    (T, H, W, 3)      uint8        RGB, gzip level 3, one chunk per frame. Lossless.
depth          (T, H, W)         uint16       millimetres along the left optical axis, rounded
                                              (±0.5 mm); 0 = no return; shuffle + gzip-1.
voxels         (T, n³ / 8)       uint8        the (n, n, n) [x, y, z] occupancy grid, C order,
                                              ``np.packbits`` (big bit order); gzip-1. Exact.
goal           (T, 3)            float32      (d, cos θ, sin θ) in the robot frame
action         (T, 2)            float32      expert (v, ω), m/s and rad/s
pose           (T, 3)            float64      (x, y, yaw) world frame
odometry       (T, 3)            float64      (x, y, yaw) in the frame of the episode's first pose
step           (T,)              int32        control-step index 0..T-1
=============  ================  ===========  =========================================================

Which of these an episode holds is the dataset's *modality* (meta.json ``modality`` and
``frame_keys``; :data:`MODALITIES`): ``stereo`` (the default) holds all of them; ``grid`` holds no
RGB images and no depth (unless collected with ``--store-depth``), only what a policy trained on
ground-truth grids reads. Datasets made before ``odometry`` existed lack it; readers derive it
from ``pose`` (:func:`stereonav.geometry.frames.odometry_from_poses`), which is what it is in simulation.

Episode attributes (``h5py`` attrs): see :data:`EPISODE_ATTRS`.
"""

from __future__ import annotations

import re
import zlib

import numpy as np

from stereonav import constants as K
from stereonav.geometry.frames import odometry_from_poses  # noqa: F401 — the schema's derived field

FORMAT_NAME = "stereonav-demonstrations"
FORMAT_VERSION = 1
"""Bump when the layout changes incompatibly; readers refuse versions they do not know."""

META_FILE = "meta.json"
REQUESTED_FIELD = "requested"
"""meta.json: the episodes asked for, ``{scene: [[start, stop), ...]}`` (datasets from before it lack it)."""
SPLIT_FILE = "split.json"
EPISODES_DIR = "episodes"
EPISODE_SUFFIX = ".h5"
TMP_SUFFIX = ".tmp"
ID_WIDTH = 5

# Per-frame datasets inside an episode file (names are the constants.py keys where one exists).
STEP = "step"
IMAGE_KEYS = (K.LEFT, K.RIGHT)
FRAME_KEYS = (K.LEFT, K.RIGHT, K.DEPTH, K.VOXELS, K.GOAL, K.ACTION, K.POSE, K.ODOMETRY, STEP)
LEGACY_FRAME_KEYS = (K.LEFT, K.RIGHT, K.DEPTH, K.VOXELS, K.GOAL, K.ACTION, K.POSE, STEP)
"""What a dataset whose meta.json has no ``frame_keys`` holds (made before modalities existed)."""
TRAINING_KEYS = (K.LEFT, K.RIGHT, K.VOXELS, K.GOAL, K.ACTION)
"""What a training sample needs by default (depth and pose are optional extras)."""

STORED_DTYPES = {
    K.LEFT: np.uint8,
    K.RIGHT: np.uint8,
    K.DEPTH: np.uint16,
    K.VOXELS: np.uint8,
    K.GOAL: np.float32,
    K.ACTION: np.float32,
    K.POSE: np.float64,
    K.ODOMETRY: np.float64,
    STEP: np.int32,
}

STEREO = "stereo"
GRID = "grid"
MODALITIES = (STEREO, GRID)
"""``stereo``: everything (images, depth, voxels, ...); ``grid``: image-free, for policies on
ground-truth grids (collected several times faster: no colour rendering, no image encoding)."""


def modality_frame_keys(modality: str, depth: bool = False) -> tuple[str, ...]:
    """The per-frame datasets an episode of ``modality`` holds (``depth``: a grid dataset keeps depth too)."""
    if modality == STEREO:
        return FRAME_KEYS
    if modality == GRID:
        return tuple(k for k in FRAME_KEYS if k not in IMAGE_KEYS and (depth or k != K.DEPTH))
    raise ValueError(f"unknown modality {modality!r}; expected one of {', '.join(MODALITIES)}")


def dataset_modality(meta: dict) -> str:
    """The modality of a dataset from its meta.json (``stereo`` when it predates the field)."""
    return str(meta.get("modality", STEREO))


def dataset_frame_keys(meta: dict) -> tuple[str, ...]:
    """The per-frame datasets every episode of this dataset stores."""
    keys = meta.get("frame_keys")
    return tuple(keys) if keys is not None else LEGACY_FRAME_KEYS


def available_keys(meta: dict) -> tuple[str, ...]:
    """The keys a reader can serve: the stored ones, plus odometry (derived from pose when not stored)."""
    stored = dataset_frame_keys(meta)
    return stored if K.ODOMETRY in stored else stored + (K.ODOMETRY,)


def missing_keys_message(meta: dict, keys, root=None, needed_by: str = "") -> str | None:
    """None when the dataset serves every key in ``keys``, else an error naming what is missing and why."""
    have = available_keys(meta)
    missing = [k for k in keys if k not in have]
    if not missing:
        return None
    modality = dataset_modality(meta)
    where = f"{root}: " if root is not None else ""
    who = f"{needed_by} needs" if needed_by else "asked for"
    hint = ""
    if modality == GRID:
        hint = (" — it is an image-free dataset (collect --modality grid); collect one with the default "
                "--modality stereo" + (" (or --store-depth for depth)" if set(missing) == {K.DEPTH} else "")
                + " for this")
    return f"{where}{who} {', '.join(missing)}, which this {modality!r} dataset does not store{hint}"


GZIP_LEVEL = 1
"""gzip level of depth and voxels (small after compression either way)."""
IMAGE_GZIP_LEVEL = 3
"""gzip level of the RGB images. Measured on rendered 336×188 frames (one core): level 3 inflates
in ~0.62 ms (level 1: ~0.72 ms) to ~60 KB (level 1: ~68 KB) and encodes in ~3.3 ms (level 1: ~1.8 ms).
A PNG-style horizontal-delta prefilter saves another ~7 % of disk but costs more to decode than
it saves in inflate time, and reading speed is the tighter budget."""
DEPTH_SCALE = 1000.0
"""Depth is stored as ``round(depth * DEPTH_SCALE)`` in uint16 (millimetres; max 65.535 m)."""

EPISODE_ATTRS = {
    "format_version": "int, FORMAT_VERSION",
    "scene": "str, scene name",
    "episode_id": "str, zero-padded episode index, unique within the scene",
    "episode_index": "int, the index the id encodes (seeds the episode's draws)",
    "split": "str, 'train' or 'val' (split_of(scene, index))",
    "num_frames": "int, T",
    "start": "float[3], start pose (x, y, yaw)",
    "goal_xy": "float[2], goal position in the world frame",
    "geodesic_distance": "float, shortest path length, metres",
    "light_seed": "int, seed of the randomised lights",
    "success": "bool, the expert reached the goal",
    "path_length": "float, distance travelled, metres",
    "collisions": "int, refused steps",
    "width": "int, image width",
    "height": "int, image height",
    "grid_n": "int, voxels per side",
}

VAL_FRACTION_DENOMINATOR = 5  # 1 in 5 episodes is validation: the paper's 80/20 split


def episode_id(index: int) -> str:
    if index < 0:
        raise ValueError(f"episode index must be non-negative, got {index}")
    return f"{index:0{ID_WIDTH}d}"


def episode_key(scene: str, ep_id: str) -> str:
    return f"{scene}/{ep_id}"


def episode_filename(scene: str, ep_id: str) -> str:
    """``<scene>__<id>.h5``; scene names with characters unsafe in a file name are rejected."""
    if not re.fullmatch(r"[A-Za-z0-9_.:-]+", scene) or "__" in scene:
        raise ValueError(f"scene name {scene!r} cannot be used in an episode file name")
    return f"{scene.replace(':', '+')}__{ep_id}{EPISODE_SUFFIX}"


def parse_episode_filename(name: str) -> tuple[str, str] | None:
    """Inverse of :func:`episode_filename`; None for anything that is not a finished episode file."""
    m = re.fullmatch(r"([A-Za-z0-9_.+-]+)__(\d+)" + re.escape(EPISODE_SUFFIX), name)
    if m is None:
        return None
    return m.group(1).replace("+", ":"), m.group(2)


def merge_ranges(ranges) -> list[list[int]]:
    """Half-open episode-index ranges ``[[start, stop), ...]`` as their sorted union, overlapping
    and touching ranges joined (the form of meta.json's ``requested``)."""
    merged: list[list[int]] = []
    for lo, hi in sorted([int(a), int(b)] for a, b in ranges):
        if merged and lo <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], hi)
        else:
            merged.append([lo, hi])
    return merged


def split_of(scene: str, index: int) -> str:
    """Train or validation for an episode: deterministic, 80/20 per scene, stable when episodes are added.

    Every fifth index is validation, with a per-scene offset (so that with few episodes per scene
    some scenes still contribute validation episodes). It depends only on (scene, index), so
    ``--resume`` and collecting more never move an episode between splits.
    """
    offset = zlib.crc32(scene.encode()) % VAL_FRACTION_DENOMINATOR
    return K.VAL if (index + offset) % VAL_FRACTION_DENOMINATOR == 0 else K.TRAIN


# -- encodings -----------------------------------------------------------------------------------
def encode_depth(depth: np.ndarray) -> np.ndarray:
    """float metres (H, W) → uint16 millimetres; non-finite or non-positive depth → 0 (no return)."""
    d = np.asarray(depth, dtype=np.float64)
    ok = np.isfinite(d) & (d > 0)
    mm = np.zeros(d.shape, dtype=np.uint16)
    mm[ok] = np.clip(np.rint(d[ok] * DEPTH_SCALE), 1, np.iinfo(np.uint16).max).astype(np.uint16)
    return mm


def decode_depth(mm: np.ndarray) -> np.ndarray:
    """uint16 millimetres → float32 metres (0 stays 0: no return)."""
    return np.asarray(mm, dtype=np.float32) / np.float32(DEPTH_SCALE)


def pack_voxels(occ: np.ndarray) -> np.ndarray:
    """(n, n, n) {0, 1} → (n³/8,) uint8 bits, C order."""
    occ = np.asarray(occ)
    if occ.ndim != 3 or len(set(occ.shape)) != 1:
        raise ValueError(f"voxels must be a cubic (n, n, n) grid, got shape {occ.shape}")
    if occ.size % 8:
        raise ValueError(f"a {occ.shape} grid does not pack into whole bytes")
    return np.packbits(occ.reshape(-1) != 0)


def unpack_voxels(bits: np.ndarray, n: int) -> np.ndarray:
    """Inverse of :func:`pack_voxels`: (n³/8,) uint8 → (n, n, n) uint8 {0, 1}."""
    return np.unpackbits(np.asarray(bits, dtype=np.uint8), count=n**3).reshape(n, n, n)


def pool_packed_voxels(bits: np.ndarray, n: int, m: int) -> np.ndarray:
    """Max-pool a packed (n, n, n) grid straight to (m, m, m) uint8, without unpacking it first.

    Equal to ``pool_grid(unpack_voxels(bits, n), m)`` but ~50× faster: max over x and y is a
    bitwise OR of whole z-columns (8 bytes = 64 voxels at once for n = 64); only the pooled
    (m, m, n) columns are unpacked to finish the max over z.
    """
    if n % m or n % 8:
        raise ValueError(f"cannot pool a packed {n}³ grid to {m}³")
    f = n // m
    nb = n // 8
    cols = np.asarray(bits, dtype=np.uint8).reshape(n, n, nb)  # [x, y, z-byte]
    if nb % 8 == 0:  # OR 8 bytes at a time
        cols = cols.view(np.uint64)
    xy = np.bitwise_or.reduce(cols.reshape(m, f, n, -1), axis=1)  # (m, n, ·): max over x
    xy = np.bitwise_or.reduce(xy.reshape(m, m, f, -1), axis=2)  # (m, m, ·): max over y
    z = np.unpackbits(np.ascontiguousarray(xy).view(np.uint8), axis=-1, count=n)  # (m, m, n)
    return z.reshape(m, m, m, f).max(axis=-1)
