"""An in-memory dataset of the policy's grid inputs: voxels, goal, action (no images).

The policy stage on ground-truth grids (``gt-grid``, and SNN's stage 2) reads only the voxels,
the goal and the action. :class:`DemoDataset` decodes them frame by frame from HDF5; this class
reads each episode once, keeps its voxels bit-packed in memory (n³ / 8 bytes a frame: 32 KB at
64³, 400 MB for 12 k frames) and unpacks one sample in microseconds, so that a policy trains at
the speed of its own arithmetic.

With ``memory="fused"`` the voxels of each frame are the episode's grids so far, fused with
odometry (:class:`~stereonav.geometry.fusion.GridFusion`), exactly as the deployed agent fuses
them step by step.

A sample is a dict keyed by the ``stereonav.constants`` names: ``voxels`` uint8 (n, n, n),
``goal`` float32 (3,), ``action`` float32 (2,).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Sequence

import numpy as np
import torch
from torch.utils.data import Dataset

from stereonav import constants as K
from stereonav.datasets import schema as S
from stereonav.datasets.reader import EpisodeReader, read_meta, select_episodes
from stereonav.errors import DatasetError
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.fusion import MEMORIES, GridFusion
from stereonav.geometry.grid import GridSpec

GRID_KEYS = (K.VOXELS, K.GOAL, K.ACTION)


class GridDataset(Dataset):
    """Frames of one split (``"train"``, ``"val"`` or ``"all"``) as (voxels, goal, action), held in memory."""

    def __init__(self, root: str | Path, split: str = K.TRAIN, memory: str = "none",
                 memory_horizon: int | None = None, scenes: Sequence[str] | None = None,
                 progress: bool = False) -> None:
        self.root = Path(root)
        self.meta = read_meta(self.root)
        self.camera = CameraSpec.from_dict(self.meta["camera"])
        self.grid = GridSpec.from_dict(self.meta["grid"])
        if memory not in MEMORIES:
            raise ValueError(f"memory must be one of {', '.join(MEMORIES)}, got {memory!r}")
        episodes = select_episodes(self.root, split, scenes)
        self.split, self.memory, self.episodes = split, memory, episodes
        self.keys = GRID_KEYS
        packed, goals, actions = [], [], []
        from tqdm import tqdm

        for info in tqdm(episodes, desc=f"load {split} grids" + (" (fused)" if memory == "fused" else ""),
                         unit="ep", disable=not progress, file=sys.stderr, leave=False):
            reader = EpisodeReader(info.path)
            try:
                bits = reader.packed_voxels()  # (T, n³/8)
                if reader.grid_n != self.grid.n:
                    raise DatasetError(f"{info.path}: {reader.grid_n}³ voxels, the dataset says {self.grid.n}³")
                if memory == "fused":
                    fusion = GridFusion(self.grid, self.camera.baseline / 2.0, memory_horizon)
                    odometry = reader.small(K.ODOMETRY)
                    bits = np.stack([np.packbits(fusion.update(S.unpack_voxels(b, self.grid.n), p).reshape(-1))
                                     for b, p in zip(bits, odometry)])
                packed.append(bits)
                goals.append(np.asarray(reader.small(K.GOAL), dtype=np.float32))
                actions.append(np.asarray(reader.small(K.ACTION), dtype=np.float32))
            finally:
                reader.close()
        self._bits = np.concatenate(packed)
        self._goal = torch.from_numpy(np.concatenate(goals))
        self._action = torch.from_numpy(np.concatenate(actions))

    def __len__(self) -> int:
        return int(self._bits.shape[0])

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        n = self.grid.n
        vox = np.unpackbits(self._bits[int(index)]).reshape(n, n, n)
        return {K.VOXELS: torch.from_numpy(vox), K.GOAL: self._goal[index], K.ACTION: self._action[index]}
