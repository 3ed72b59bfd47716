"""An in-memory dataset of the policy's grid inputs: voxels, goal, action (no images).

The policy stage on ground-truth grids (``gt-grid``, and SNN's stage 2) reads only the voxels,
the goal and the action. :class:`DemoDataset` decodes them frame by frame from HDF5; this class
reads each episode once, keeps its voxels bit-packed in memory (n³ / 8 bytes a frame: 32 KB at
64³, 400 MB for 12 k frames) and unpacks one sample in microseconds, so that a policy trains at
the speed of its own arithmetic.

With ``memory="fused"`` the voxels of each frame are the episode's grids so far, fused with
odometry (:class:`~stereonav.geometry.fusion.GridFusion`), exactly as the deployed agent fuses
them step by step.

With ``guidance="waypoint"`` a sample also holds ``waypoint`` float32 (3,): the point the
expert steered to at that frame (:func:`~stereonav.expert.guidance.expert_waypoints`, a replay
of the expert over the recorded poses on the scene's map from the scene registry). The replay
costs ~1 ms a frame, so the waypoints are cached in ``ROOT/derived/expert_waypoints.npz``, keyed
by episode file and checked against its frame count.

A sample is a dict keyed by the ``stereonav.constants`` names: ``voxels`` uint8 (n, n, n),
``goal`` float32 (3,), ``action`` float32 (2,) (and ``waypoint`` float32 (3,)).
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import Dataset

from stereonav import constants as K
from stereonav.atomic import atomic_write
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
                 progress: bool = False, guidance: str = "none") -> None:
        self.root = Path(root)
        self.meta = read_meta(self.root)
        self.camera = CameraSpec.from_dict(self.meta["camera"])
        self.grid = GridSpec.from_dict(self.meta["grid"])
        if memory not in MEMORIES:
            raise ValueError(f"memory must be one of {', '.join(MEMORIES)}, got {memory!r}")
        if guidance not in K.GUIDANCES:
            raise ValueError(f"guidance must be one of {', '.join(K.GUIDANCES)}, got {guidance!r}")
        episodes = select_episodes(self.root, split, scenes)
        self.split, self.memory, self.guidance, self.episodes = split, memory, guidance, episodes
        self.keys = GRID_KEYS + ((K.WAYPOINT,) if guidance == "waypoint" else ())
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
        self._waypoint = None
        if guidance == "waypoint":
            self._waypoint = torch.from_numpy(np.concatenate(load_expert_waypoints(self.root, episodes, self.meta,
                                                                                   progress=progress)))

    def __len__(self) -> int:
        return int(self._bits.shape[0])

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        n = self.grid.n
        vox = np.unpackbits(self._bits[int(index)]).reshape(n, n, n)
        sample = {K.VOXELS: torch.from_numpy(vox), K.GOAL: self._goal[index], K.ACTION: self._action[index]}
        if self._waypoint is not None:
            sample[K.WAYPOINT] = self._waypoint[index]
        return sample


WAYPOINT_CACHE = Path("derived") / "expert_waypoints.npz"


def check_waypoint_scenes(meta: dict, root: Path) -> None:
    """Raise :class:`DatasetError` unless the scene registry can build the map of every scene in ``meta``.

    The expert's waypoints are replayed on the scenes' maps, so a dataset of scenes the registry
    does not know (e.g. synthetic test data) cannot train a waypoint-guided policy.
    """
    from stereonav.sim.scenes import get_scene

    unknown = []
    for scene in meta.get("scenes", []):
        try:
            get_scene(scene)
        except Exception:
            unknown.append(scene)
    if unknown:
        raise DatasetError(f"{root}: waypoint guidance replays the expert on each scene's map, and the scene "
                           f"registry does not know {', '.join(map(repr, unknown))}; train without it "
                           "(--model-option guidance=none, or --recipe paper)")


def load_expert_waypoints(root: Path, episodes, meta: dict, progress: bool = False) -> list[np.ndarray]:
    """Per episode of ``episodes``, its (T, 3) expert waypoints: from the cache, else replayed (and cached)."""

    from tqdm import tqdm

    from stereonav.expert.agent import collection_expert_config
    from stereonav.expert.guidance import expert_waypoints
    from stereonav.navigation.occupancy import OccupancyMap
    from stereonav.sim.scenes import MAP_RESOLUTION, get_scene

    cache_path = Path(root) / WAYPOINT_CACHE
    cache: dict[str, np.ndarray] = {}
    if cache_path.is_file():
        try:
            with np.load(cache_path) as z:
                cache = {k: z[k] for k in z.files}
        except (OSError, ValueError):  # a corrupt cache is rebuilt, never trusted
            cache = {}
    expert = collection_expert_config(meta.get("config", {}))
    maps: dict[str, OccupancyMap] = {}
    out, added = [], False
    for info in tqdm(episodes, desc="expert waypoints", unit="ep", disable=not progress, file=sys.stderr, leave=False):
        key = Path(info.path).name
        reader = EpisodeReader(info.path)
        try:
            n_frames = int(reader.attrs["num_frames"])
            cached = cache.get(key)
            if cached is not None and len(cached) == n_frames:
                out.append(cached.astype(np.float32))
                continue
            scene = str(reader.attrs["scene"])
            if scene not in maps:
                try:
                    grid, origin = get_scene(scene).occupancy()
                except Exception as exc:
                    raise DatasetError(f"{info.path}: waypoint guidance replays the expert on the map of scene "
                                       f"{scene!r}, which the scene registry cannot build ({exc})") from exc
                maps[scene] = OccupancyMap(grid, origin, MAP_RESOLUTION)
            wp = expert_waypoints(maps[scene], reader.attrs["start"], reader.attrs["goal_xy"],
                                  reader.small(K.POSE), expert)
        finally:
            reader.close()
        cache[key] = wp
        out.append(wp)
        added = True
    if added:
        cache_path.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(cache_path, "wb") as fh:
            np.savez(fh, **cache)  # type: ignore[arg-type]  # numpy's stub types **kwds as its allow_pickle: bool
    return out
