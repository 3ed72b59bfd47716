"""A lazy PyTorch ``Dataset`` over the frames of a demonstration dataset.

Only the index (episode paths and frame counts) lives in memory; each ``__getitem__`` opens the
episode file it needs (handles are cached per process, a bounded number) and decodes one frame.
Safe with ``DataLoader(num_workers > 0)``: handles are opened in the worker that uses them.

A sample is a dict keyed by the ``stereonav.constants`` names:

==========  =====================================  =========================================
key         tensor                                 notes
==========  =====================================  =========================================
left/right  uint8 (3, H, W)                        ``image_layout="hwc"`` gives (H, W, 3)
voxels      uint8 (n, n, n), {0, 1}, [x, y, z]     n = ``grid_n``: 64, or max-pooled to 16 / 4
goal        float32 (3,)                           (d, cos θ, sin θ) in the robot frame
action      float32 (2,)                           expert (v, ω)
depth       float32 (H, W), metres; 0 = no return  only when asked for in ``keys``
pose        float32 (3,)                           (x, y, yaw); only when asked for
odometry    float32 (3,)                           (x, y, yaw) in the episode's start frame;
                                                   only when asked for
step        int64 ()                               control-step index; only when asked for
waypoint    float32 (3,)                           (d, cos θ, sin θ) of the expert's target;
                                                   only with ``guidance="waypoint"``
==========  =====================================  =========================================

An image-free dataset (``collect --modality grid``) serves every key but ``left`` / ``right``
(and ``depth`` unless it was collected with ``--store-depth``); asking it for one is a
``DatasetError`` that says so, raised here, before any frame is read.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from stereonav import constants as K
from stereonav.datasets import schema as S
from stereonav.datasets.reader import HandleCache, read_meta, select_episodes
from stereonav.errors import DatasetError
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec

VALID_KEYS = (K.LEFT, K.RIGHT, K.DEPTH, K.VOXELS, K.GOAL, K.ACTION, K.POSE, K.ODOMETRY, S.STEP)


class DemoDataset(Dataset):
    """Frames of the episodes of one split (``"train"``, ``"val"`` or ``"all"``)."""

    def __init__(
        self,
        root: str | Path,
        split: str = K.TRAIN,
        keys: Sequence[str] = S.TRAINING_KEYS,
        grid_n: int = 64,
        image_layout: str = "chw",
        scenes: Sequence[str] | None = None,
        max_open_files: int = 64,
        guidance: str = "none",
    ) -> None:
        self.root = Path(root)
        self.meta = read_meta(self.root)
        self.camera = CameraSpec.from_dict(self.meta["camera"])
        self.grid = GridSpec.from_dict(self.meta["grid"])
        unknown = [k for k in keys if k not in VALID_KEYS]
        if unknown:
            raise ValueError(f"unknown sample keys {unknown}; valid: {', '.join(VALID_KEYS)}")
        problem = S.missing_keys_message(self.meta, keys, self.root)
        if problem:
            raise DatasetError(problem)
        self.modality = S.dataset_modality(self.meta)
        if self.grid.n % grid_n:
            raise ValueError(f"grid_n={grid_n} does not divide the stored {self.grid.n}³ grid (use 64, 16 or 4)")
        if guidance not in K.GUIDANCES:
            raise ValueError(f"guidance must be one of {', '.join(K.GUIDANCES)}, got {guidance!r}")
        if image_layout not in ("chw", "hwc"):
            raise ValueError(f"image_layout must be 'chw' or 'hwc', got {image_layout!r}")
        self.split = split
        self.keys = tuple(keys)
        self.grid_n = int(grid_n)
        self.image_layout = image_layout
        episodes = select_episodes(self.root, split, scenes)
        self.episodes = episodes
        self._paths = [e.path for e in episodes]
        counts = np.array([e.num_frames for e in episodes], dtype=np.int64)
        self._ends = np.cumsum(counts)  # frame i lives in episode searchsorted(ends, i, 'right')
        self._handles = HandleCache(max_open_files)
        self._waypoint = None
        if guidance == "waypoint":  # the expert's targets (stereonav.datasets.grid_dataset), cached
            from stereonav.datasets.grid_dataset import load_expert_waypoints

            self._waypoint = torch.from_numpy(np.concatenate(load_expert_waypoints(self.root, episodes, self.meta)))
            self.keys = self.keys + (K.WAYPOINT,)

    def __len__(self) -> int:
        return int(self._ends[-1])

    def locate(self, index: int) -> tuple[int, int]:
        """(episode number in ``self.episodes``, step) of a flat frame index."""
        if not 0 <= index < len(self):
            raise IndexError(f"frame index {index} out of range 0..{len(self) - 1}")
        e = int(np.searchsorted(self._ends, index, side="right"))
        start = int(self._ends[e - 1]) if e else 0
        return e, index - start

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        e, t = self.locate(int(index))
        reader = self._handles.get(self._paths[e])
        arrays = reader.frame(t, tuple(k for k in self.keys if k != K.WAYPOINT), self.grid_n)
        out: dict[str, torch.Tensor] = {}
        if self._waypoint is not None:
            out[K.WAYPOINT] = self._waypoint[int(index)]
        for key, arr in arrays.items():
            if key in S.IMAGE_KEYS:
                img = torch.from_numpy(arr)  # (H, W, 3) uint8
                out[key] = img.permute(2, 0, 1) if self.image_layout == "chw" else img  # (3, H, W)
            elif key in (K.POSE, K.ODOMETRY):
                out[key] = torch.from_numpy(np.asarray(arr, dtype=np.float32))
            elif key == S.STEP:
                out[key] = torch.tensor(int(arr), dtype=torch.int64)
            else:
                out[key] = torch.from_numpy(np.ascontiguousarray(arr))
        return out

    def close(self) -> None:
        self._handles.close()
