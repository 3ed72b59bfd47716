"""Writing a dataset: ``meta.json`` and one HDF5 file per episode, each written atomically.

An episode is streamed into ``episodes/.<name>.h5.tmp`` frame by frame (so memory stays flat for
long episodes), then flushed, fsync'ed and renamed to ``episodes/<name>.h5`` with ``os.replace``.
A process killed at any moment therefore leaves only whole episode files plus, at most, a
temporary file that readers ignore and ``--resume`` deletes.
"""

from __future__ import annotations

import datetime as _dt
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from stereonav import constants as K
from stereonav.atomic import commit, write_json
from stereonav.datasets import schema as S
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec
from stereonav.geometry.robot import RobotSpec


def write_json_atomic(path: Path, payload: Any) -> None:
    """Write JSON to ``path`` whole or not at all (:mod:`stereonav.atomic`)."""
    write_json(path, payload)


def make_meta(
    camera: CameraSpec,
    grid: GridSpec,
    robot: RobotSpec,
    scenes: list[str],
    config: dict[str, Any] | None = None,
    modality: str = S.STEREO,
    frame_keys: tuple[str, ...] | None = None,
) -> dict[str, Any]:
    """The dataset-level metadata (``meta.json``): everything needed to interpret the episode files.

    ``frame_keys``: the per-frame datasets of every episode (default: all of ``modality``'s).
    """
    keys = S.modality_frame_keys(modality) if frame_keys is None else tuple(frame_keys)
    unknown = [k for k in keys if k not in S.FRAME_KEYS]
    if unknown:
        raise ValueError(f"unknown frame keys {unknown}; known: {', '.join(S.FRAME_KEYS)}")
    return {
        "format": S.FORMAT_NAME,
        "format_version": S.FORMAT_VERSION,
        "modality": modality,
        "frame_keys": list(keys),
        "created": _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        "camera": camera.to_dict(),
        "intrinsics": camera.intrinsics.tolist(),
        "baseline": camera.baseline,
        "resolution": [camera.width, camera.height],
        "grid": grid.to_dict(),
        "robot": {
            "radius": robot.radius,
            "v_max": robot.v_max,
            "w_max": robot.w_max,
            "control_period": robot.control_period,
        },
        "control_period": robot.control_period,
        "scenes": list(scenes),
        "split": {
            "rule": "val iff (episode_index + crc32(scene) % 5) % 5 == 0",
            "val_fraction": 1.0 / S.VAL_FRACTION_DENOMINATOR,
        },
        "depth_scale": S.DEPTH_SCALE,
        "config": dict(config or {}),
    }


def write_meta(root: Path, meta: dict[str, Any]) -> None:
    root = Path(root)
    (root / S.EPISODES_DIR).mkdir(parents=True, exist_ok=True)
    write_json_atomic(root / S.META_FILE, meta)


def write_split(root: Path, keys_by_split: dict[str, list[str]]) -> None:
    """``split.json``: a listing of the episode keys per split (the episodes' own attrs are the truth)."""
    payload = {K.TRAIN: sorted(keys_by_split.get(K.TRAIN, [])), K.VAL: sorted(keys_by_split.get(K.VAL, []))}
    write_json_atomic(Path(root) / S.SPLIT_FILE, payload)


class EpisodeWriter:
    """Streams one episode into a temporary HDF5 file; :meth:`commit` makes it appear atomically.

    Use as a context manager: leaving the block without :meth:`commit` (or through an exception)
    deletes the temporary file, so nothing half-written can be mistaken for an episode::

        with EpisodeWriter(root, scene, index, camera, grid) as w:
            for ...:
                w.add_frame(left=..., right=..., depth=..., voxels=..., goal=..., action=..., pose=...)
            w.commit(success=True, start=..., goal_xy=..., geodesic_distance=..., light_seed=...)

    ``keys`` (the dataset's ``frame_keys``) says which per-frame datasets the file holds: an
    image-free episode (``S.modality_frame_keys("grid")``) takes no ``left`` / ``right`` / ``depth``.
    ``odometry`` is not passed: it is the poses relative to the first (:func:`S.odometry_from_poses`).
    """

    def __init__(
        self,
        root: Path,
        scene: str,
        index: int,
        camera: CameraSpec,
        grid: GridSpec,
        overwrite: bool = False,
        keys: tuple[str, ...] = S.FRAME_KEYS,
    ) -> None:
        for k in (K.VOXELS, K.GOAL, K.ACTION, K.POSE, S.STEP):
            if k not in keys:
                raise ValueError(f"every episode stores {k!r}; keys {list(keys)} lack it")
        self.keys = tuple(keys)
        self.root = Path(root)
        self.scene = scene
        self.index = int(index)
        self.episode_id = S.episode_id(self.index)
        self.camera = camera
        self.grid = grid
        name = S.episode_filename(scene, self.episode_id)
        directory = self.root / S.EPISODES_DIR
        directory.mkdir(parents=True, exist_ok=True)
        self.path = directory / name
        self.tmp_path = directory / f".{name}{S.TMP_SUFFIX}"
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"episode {S.episode_key(scene, self.episode_id)} already exists: {self.path}")
        self._h5: h5py.File | None = h5py.File(self.tmp_path, "w")
        self._n = 0
        self._small: dict[str, list[np.ndarray]] = {K.GOAL: [], K.ACTION: [], K.POSE: []}
        self._committed = False
        h, w = camera.height, camera.width
        nbytes = grid.n**3 // 8
        gz = {"compression": "gzip", "compression_opts": S.GZIP_LEVEL}
        gz_img = {"compression": "gzip", "compression_opts": S.IMAGE_GZIP_LEVEL}
        f = self._h5
        img = {"shape": (0, h, w, 3), "dtype": np.uint8, "maxshape": (None, h, w, 3), "chunks": (1, h, w, 3)}
        self._big = {}
        for key in S.IMAGE_KEYS:
            if key in self.keys:
                self._big[key] = f.create_dataset(key, **img, **gz_img)
        if K.DEPTH in self.keys:
            self._big[K.DEPTH] = f.create_dataset(
                K.DEPTH, (0, h, w), np.uint16, maxshape=(None, h, w), chunks=(1, h, w), shuffle=True, **gz
            )
            self._big[K.DEPTH].attrs["scale"] = S.DEPTH_SCALE
            self._big[K.DEPTH].attrs["units"] = "mm"
        self._big[K.VOXELS] = f.create_dataset(
            K.VOXELS, (0, nbytes), np.uint8, maxshape=(None, nbytes), chunks=(1, nbytes), **gz
        )
        self._big[K.VOXELS].attrs["grid_n"] = grid.n
        self._big[K.VOXELS].attrs["packing"] = "np.packbits, C order over [x, y, z]"

    def __len__(self) -> int:
        return self._n

    def add_frame(
        self,
        *,
        left: np.ndarray | None = None,
        right: np.ndarray | None = None,
        depth: np.ndarray | None = None,
        voxels: np.ndarray,
        goal: np.ndarray,
        action: np.ndarray,
        pose: np.ndarray,
    ) -> None:
        """Append control step ``len(self)``: the observation at that step and the action taken from it.

        ``left``, ``right`` and ``depth`` are required exactly when the writer's ``keys`` hold them.
        """
        if self._h5 is None:
            raise RuntimeError("episode writer is closed")
        h, w = self.camera.height, self.camera.width
        given = {K.LEFT: left, K.RIGHT: right, K.DEPTH: depth}
        for name, arr in given.items():
            if (arr is None) == (name in self._big):  # a dataset stored without data, or data with nowhere to go
                raise ValueError(f"{name} is {'missing' if arr is None else 'given'}, but this episode "
                                 f"{'stores' if name in self._big else 'does not store'} it (keys {list(self.keys)})")
        for name in S.IMAGE_KEYS:
            img = given[name]
            if img is not None and (img.shape != (h, w, 3) or img.dtype != np.uint8):
                raise ValueError(f"{name} image must be ({h}, {w}, 3) uint8, got {img.shape} {img.dtype}")
        if depth is not None and depth.shape != (h, w):
            raise ValueError(f"depth must be ({h}, {w}), got {depth.shape}")
        if voxels.shape != self.grid.shape:
            raise ValueError(f"voxels must be {self.grid.shape}, got {voxels.shape}")
        i = self._n
        for ds in self._big.values():
            ds.resize(i + 1, axis=0)
        for name in S.IMAGE_KEYS:
            if name in self._big:
                self._big[name][i] = given[name]
        if depth is not None:
            self._big[K.DEPTH][i] = S.encode_depth(depth)
        self._big[K.VOXELS][i] = S.pack_voxels(voxels)
        self._small[K.GOAL].append(np.asarray(goal, np.float32).reshape(3))
        self._small[K.ACTION].append(np.asarray(action, np.float32).reshape(2))
        self._small[K.POSE].append(np.asarray(pose, np.float64).reshape(3))
        self._n += 1

    def commit(
        self,
        *,
        start,
        goal_xy,
        geodesic_distance: float,
        light_seed: int,
        success: bool,
        path_length: float = 0.0,
        collisions: int = 0,
        extra_attrs: dict[str, Any] | None = None,
    ) -> Path:
        """Write the small datasets and attributes, fsync, and rename the file into place."""
        if self._h5 is None:
            raise RuntimeError("episode writer is closed")
        if self._n == 0:
            raise ValueError(f"episode {S.episode_key(self.scene, self.episode_id)} has no frames")
        f = self._h5
        for key, rows in self._small.items():
            f.create_dataset(key, data=np.stack(rows).astype(S.STORED_DTYPES[key]))
        if K.ODOMETRY in self.keys:
            f.create_dataset(K.ODOMETRY, data=S.odometry_from_poses(np.stack(self._small[K.POSE])))
        f.create_dataset(S.STEP, data=np.arange(self._n, dtype=np.int32))
        attrs = {
            "format_version": S.FORMAT_VERSION,
            "scene": self.scene,
            "episode_id": self.episode_id,
            "episode_index": self.index,
            "split": S.split_of(self.scene, self.index),
            "num_frames": self._n,
            "start": np.asarray(start, np.float64).reshape(3),
            "goal_xy": np.asarray(goal_xy, np.float64).reshape(2),
            "geodesic_distance": float(geodesic_distance),
            "light_seed": int(light_seed),
            "success": bool(success),
            "path_length": float(path_length),
            "collisions": int(collisions),
            "width": self.camera.width,
            "height": self.camera.height,
            "grid_n": self.grid.n,
        }
        attrs.update(extra_attrs or {})
        for k, v in attrs.items():
            f.attrs[k] = v
        f.flush()
        f.close()
        self._h5 = None
        commit(self.tmp_path, self.path)  # data on disk before the rename makes it visible
        self._committed = True
        return self.path

    def abort(self) -> None:
        """Drop the episode: close and delete the temporary file."""
        if self._h5 is not None:
            try:
                self._h5.close()
            finally:
                self._h5 = None
        if not self._committed:
            self.tmp_path.unlink(missing_ok=True)

    def __enter__(self) -> EpisodeWriter:
        return self

    def __exit__(self, *exc) -> None:
        if not self._committed:
            self.abort()
