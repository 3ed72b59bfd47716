"""Reading a dataset: metadata, the episode index, and single frames decoded on demand.

Nothing here loads images or voxels for more than the frame asked for. Each process keeps its
own small cache of open HDF5 handles (handles are never shared across ``fork``: a child that
finds handles opened by its parent drops them and opens its own), so the reader is safe inside
PyTorch ``DataLoader`` workers.
"""

from __future__ import annotations

import json
import os
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from stereonav import constants as K
from stereonav.datasets import schema as S
from stereonav.errors import DatasetError
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec

SMALL_KEYS = (K.GOAL, K.ACTION, K.POSE, K.ODOMETRY, S.STEP)
"""Per-frame vectors, a few bytes each: read whole when an episode is opened."""


@dataclass(frozen=True)
class EpisodeInfo:
    """What the index knows about one episode file (read from its attributes)."""

    key: str
    scene: str
    episode_id: str
    index: int
    split: str
    num_frames: int
    path: Path
    success: bool = True


def read_meta(root: Path) -> dict:
    """``meta.json`` of a dataset; DatasetError when missing, unreadable or of an unknown version."""
    path = Path(root) / S.META_FILE
    if not path.is_file():
        raise DatasetError(f"{root}: not a stereonav dataset (no {S.META_FILE})")
    try:
        meta = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise DatasetError(f"{path}: unreadable ({exc})") from exc
    version = meta.get("format_version")
    if meta.get("format") != S.FORMAT_NAME or version != S.FORMAT_VERSION:
        raise DatasetError(
            f"{path}: format {meta.get('format')!r} version {version!r}; this stereonav reads "
            f"{S.FORMAT_NAME!r} version {S.FORMAT_VERSION}"
        )
    return meta


def episode_files(root: Path) -> list[Path]:
    """Finished episode files, sorted by name (temporary files are not episodes)."""
    directory = Path(root) / S.EPISODES_DIR
    if not directory.is_dir():
        return []
    return sorted(p for p in directory.iterdir() if S.parse_episode_filename(p.name) is not None)


def temporary_files(root: Path) -> list[Path]:
    """Leftovers of episodes whose writer was killed."""
    directory = Path(root) / S.EPISODES_DIR
    if not directory.is_dir():
        return []
    return sorted(p for p in directory.iterdir() if p.name.endswith(S.TMP_SUFFIX))


def _attr_str(value) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def read_episode_info(path: Path) -> EpisodeInfo:
    """The index entry of one episode file; DatasetError naming the file when it cannot be read."""
    parsed = S.parse_episode_filename(path.name)
    label = f"{parsed[0]}/{parsed[1]}" if parsed else path.name
    try:
        with h5py.File(path, "r") as f:
            a = f.attrs
            scene, ep_id = _attr_str(a["scene"]), _attr_str(a["episode_id"])
            return EpisodeInfo(
                key=S.episode_key(scene, ep_id),
                scene=scene,
                episode_id=ep_id,
                index=int(a["episode_index"]),
                split=_attr_str(a["split"]),
                num_frames=int(a["num_frames"]),
                path=path,
                success=bool(a.get("success", True)),
            )
    except (OSError, KeyError, ValueError) as exc:
        raise DatasetError(f"{path}: cannot read episode {label} ({exc})") from exc


def scan_episodes(root: Path) -> list[EpisodeInfo]:
    """Index of every finished episode of a dataset, sorted by (scene, index)."""
    infos = [read_episode_info(p) for p in episode_files(root)]
    return sorted(infos, key=lambda e: (e.scene, e.index))


def select_episodes(root: Path, split: str, scenes=None) -> list[EpisodeInfo]:
    """The finished episodes of ``split`` (``"train"``, ``"val"`` or ``"all"``), optionally of some
    scenes only; DatasetError when none is left."""
    if split not in (K.TRAIN, K.VAL, "all"):
        raise ValueError(f"split must be 'train', 'val' or 'all', got {split!r}")
    episodes = [e for e in scan_episodes(root) if split == "all" or e.split == split]
    if scenes is not None:
        episodes = [e for e in episodes if e.scene in set(scenes)]
    if not episodes:
        raise DatasetError(f"{root}: no episodes in split {split!r}" + (f" for scenes {list(scenes)}" if scenes else ""))
    return episodes


class EpisodeReader:
    """One open episode file. Frames are decoded on demand; goal/action/pose are read once."""

    def __init__(self, path: Path, rdcc_nbytes: int = 0) -> None:
        self.path = Path(path)
        # No chunk cache: random access rarely hits the same chunk twice, and a cache per dataset
        # per open file would grow with the number of episodes a worker touches.
        self._f = h5py.File(self.path, "r", rdcc_nbytes=rdcc_nbytes)
        a = self._f.attrs
        self.scene = _attr_str(a["scene"])
        self.episode_id = _attr_str(a["episode_id"])
        self.num_frames = int(a["num_frames"])
        self.attrs = {k: (_attr_str(v) if isinstance(v, (bytes, str)) else v) for k, v in a.items()}
        self._ds = {k: self._f[k] for k in self._f.keys()}
        self._small = {k: self._ds[k][()] for k in SMALL_KEYS if k in self._ds}
        if K.ODOMETRY not in self._small and K.POSE in self._small:  # made before odometry was stored
            self._small[K.ODOMETRY] = S.odometry_from_poses(self._small[K.POSE])
        self.grid_n = int(self._ds[K.VOXELS].attrs.get("grid_n", a.get("grid_n", 64)))
        depth = self._ds.get(K.DEPTH)  # an image-free episode may have none
        self._depth_scale = float(depth.attrs.get("scale", S.DEPTH_SCALE)) if depth is not None else S.DEPTH_SCALE

    def __len__(self) -> int:
        return self.num_frames

    def close(self) -> None:
        if self._f is not None:
            try:
                self._f.close()
            except Exception:  # noqa: BLE001 - closing a handle inherited through fork may fail; harmless
                pass
            self._f = None

    @property
    def keys(self) -> tuple[str, ...]:
        """The per-frame keys this episode serves (odometry included, derived when not stored)."""
        return tuple(k for k in S.FRAME_KEYS if k in self._ds or k in self._small)

    def _chunk(self, key: str, t: int) -> np.ndarray:
        ds = self._ds.get(key)
        if ds is None:
            raise KeyError(f"{self.path.name}: this episode stores no {key!r} (it holds {', '.join(self.keys)}; "
                           "an image-free dataset, collect --modality grid, has no images)")
        return ds[t]

    def image(self, key: str, t: int) -> np.ndarray:
        """(H, W, 3) uint8 RGB of camera ``key`` (LEFT or RIGHT) at step ``t``."""
        return self._chunk(key, t)

    def depth(self, t: int) -> np.ndarray:
        """(H, W) float32 metres; 0 where there was no return."""
        return self._chunk(K.DEPTH, t).astype(np.float32) / np.float32(self._depth_scale)

    def voxels(self, t: int, grid_n: int | None = None) -> np.ndarray:
        """(n, n, n) uint8 {0, 1} ground-truth occupancy at step ``t``, max-pooled to ``grid_n`` if given."""
        bits = self._chunk(K.VOXELS, t)
        if grid_n is not None and grid_n != self.grid_n:
            return S.pool_packed_voxels(bits, self.grid_n, grid_n)  # = pool_grid(unpacked, grid_n), faster
        return S.unpack_voxels(bits, self.grid_n)

    def packed_voxels(self) -> np.ndarray:
        """(T, n³ / 8) uint8: every frame's grid as stored (``np.packbits``), read in one go."""
        return np.asarray(self._ds[K.VOXELS][()])

    def small(self, key: str) -> np.ndarray:
        """The whole (T, ...) array of a per-frame vector (GOAL, ACTION, POSE, ODOMETRY, STEP)."""
        return self._small[key]

    def frame(self, t: int, keys: Iterable[str] = S.TRAINING_KEYS, grid_n: int | None = None) -> dict[str, np.ndarray]:
        """Decoded arrays of step ``t`` for the requested keys."""
        if not 0 <= t < self.num_frames:
            raise IndexError(f"{self.path.name}: frame {t} out of range 0..{self.num_frames - 1}")
        out: dict[str, np.ndarray] = {}
        for key in keys:
            if key in S.IMAGE_KEYS:
                out[key] = self.image(key, t)
            elif key == K.DEPTH:
                out[key] = self.depth(t)
            elif key == K.VOXELS:
                out[key] = self.voxels(t, grid_n)
            elif key in self._small:
                out[key] = self._small[key][t]
            else:
                raise KeyError(f"unknown frame key {key!r}; known: {', '.join(S.FRAME_KEYS)}")
        return out


class HandleCache:
    """Per-process LRU of open :class:`EpisodeReader` objects (bounded, fork-aware)."""

    def __init__(self, max_open: int = 64) -> None:
        self.max_open = max_open
        self._pid = os.getpid()
        self._open: OrderedDict[Path, EpisodeReader] = OrderedDict()

    def get(self, path: Path) -> EpisodeReader:
        if os.getpid() != self._pid:  # forked: the parent's handles are not ours to use
            self._open = OrderedDict()
            self._pid = os.getpid()
        reader = self._open.get(path)
        if reader is None:
            reader = EpisodeReader(path)
            self._open[path] = reader
            while len(self._open) > self.max_open:
                _, old = self._open.popitem(last=False)
                old.close()
        else:
            self._open.move_to_end(path)
        return reader

    def close(self) -> None:
        if os.getpid() == self._pid:
            for r in self._open.values():
                r.close()
        self._open = OrderedDict()

    def __getstate__(self):  # pickled into spawned workers: start empty there
        return {"max_open": self.max_open}

    def __setstate__(self, state) -> None:
        HandleCache.__init__(self, state["max_open"])


class DatasetReader:
    """A dataset directory: metadata, episode index by split, and frame access.

    >>> ds = DatasetReader("data/demos")          # doctest: +SKIP
    >>> ds.frame(ds.episodes("train")[0], 0)       # doctest: +SKIP
    """

    def __init__(self, root: Path, max_open: int = 64) -> None:
        self.root = Path(root)
        self.meta = read_meta(self.root)
        self.camera = CameraSpec.from_dict(self.meta["camera"])
        self.grid = GridSpec.from_dict(self.meta["grid"])
        self.modality = S.dataset_modality(self.meta)
        self.keys = S.available_keys(self.meta)
        """What a frame can hold: ``stereo`` datasets everything, ``grid`` ones no images."""
        self.index = scan_episodes(self.root)
        self._handles = HandleCache(max_open)

    def episodes(self, split: str = "all") -> list[EpisodeInfo]:
        if split == "all":
            return list(self.index)
        if split not in (K.TRAIN, K.VAL):
            raise ValueError(f"split must be 'train', 'val' or 'all', got {split!r}")
        return [e for e in self.index if e.split == split]

    def open(self, episode: EpisodeInfo) -> EpisodeReader:
        return self._handles.get(episode.path)

    def frame(self, episode: EpisodeInfo, t: int, keys: Iterable[str] = S.TRAINING_KEYS, grid_n: int | None = None):
        return self.open(episode).frame(t, keys, grid_n)

    def close(self) -> None:
        self._handles.close()

    def __enter__(self) -> DatasetReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
