"""Log a run to a Rerun recording (``--rerun FILE.rrd`` of ``demo``, ``eval`` and ``drive``; docs/rerun.md).

Rerun is optional (``pip install -e .[rerun]``) and imported only when a :class:`RerunLogger` is
built, so nothing imports it unless ``--rerun`` is given.

Timelines: ``step`` counts control steps over the whole run (it never goes back, so a recording of
several episodes scrubs cleanly); ``episode_step`` is the step within the episode and ``episode``
the episode's index in the run (eval and demo).

Frames:

- ``robot/``: the robot frame, x forward, y left, z up, in metres, origin on the floor at the
  robot's pose (between the two cameras). The voxel grid (``GridSpec``: x left, y up from the
  floor, z forward, centred on the left camera) maps to it as ``(z, x + baseline/2, y)``.
- ``map/``: the scene's top-down occupancy map in its own pixels (column = world +x, row = world
  -y, so north is up); the path, the robot and the goal are drawn in the same pixels over it.
- ``odometry/`` (``drive``, no map): the start frame seen from above in metres, as a 2-D view
  draws it: ``(-y, -x)``, so forward is up and left is left.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stereonav.errors import StereoNavError
from stereonav.geometry.grid import GridSpec

VOXEL_THRESHOLD = 0.5
"""Occupancy probability above which a predicted voxel is drawn as a box."""
JPEG_QUALITY = 85
"""The camera images are stored as JPEG (a raw 336x188 pair is ~380 kB a step)."""
PREDICTED_RGBA = (255, 140, 30, 200)
GROUND_TRUTH_RGBA = (40, 170, 80, 120)


def import_rerun() -> Any:
    """The ``rerun`` module, or an error that names the fix."""
    try:
        import rerun as rr
    except ImportError as exc:
        raise StereoNavError("--rerun needs the Rerun SDK: pip install -e .[rerun] (or pip install rerun-sdk)") from exc
    return rr


def voxels_to_boxes(prob: np.ndarray, grid: GridSpec | None = None, baseline: float = 0.0,
                    threshold: float = VOXEL_THRESHOLD) -> tuple[np.ndarray, np.ndarray]:
    """Occupied voxels of an (n, n, n) [x, y, z] grid → ``(centres (N, 3), half sizes (N, 3))`` in the robot frame.

    ``grid``: the full grid the model was trained on (default ``GridSpec()``), coarsened to ``n``;
    ``baseline``: the stereo baseline, metres (the grid is centred on the left camera).
    """
    p = np.asarray(prob, dtype=np.float32)
    if p.ndim != 3 or len(set(p.shape)) != 1:
        raise ValueError(f"voxels must be a cubic (n, n, n) grid, got shape {p.shape}")
    base = grid or GridSpec()
    g = base if base.n == p.shape[0] else base.coarsen(p.shape[0])
    ix, iy, iz = np.nonzero(p > threshold)
    c = g.voxel_centre(ix, iy, iz)  # (3, N): x left, y up, z forward
    centres = np.stack([c[2], c[0] + baseline / 2.0, c[1]], axis=1).astype(np.float32)
    half = np.full_like(centres, g.voxel_size / 2.0)
    return centres, half


class RerunLogger:
    """One ``.rrd`` recording of a run; call :meth:`close` (or use it as a context manager) at the end."""

    def __init__(self, path: str | Path, application_id: str = "stereonav", grid: GridSpec | None = None,
                 baseline: float = 0.0):
        self.rr = import_rerun()
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.rec = self.rr.RecordingStream(application_id)
        self.rec.save(str(self.path))
        self.grid, self.baseline = grid, baseline
        self.step = -1
        self.episode = -1
        self._episode_step = -1
        self._map: Any = None
        self._path: list[list[float]] = []
        self.rec.log("robot", self.rr.ViewCoordinates.FLU, static=True)  # x forward, y left, z up

    # time
    def new_episode(self, name: str = "") -> None:
        """The next episode begins (its ``episode_step`` restarts at 0)."""
        self.episode += 1
        self._episode_step = -1
        self._path = []
        self.advance()
        if name:
            self.rec.log("log", self.rr.TextLog(f"episode {self.episode}: {name}", level="INFO"))

    def advance(self, episode_step: int | None = None) -> None:
        """The next control step; ``episode_step``: the step within the episode (default: one more)."""
        self.step += 1
        self._episode_step = self._episode_step + 1 if episode_step is None else int(episode_step)
        self.rec.set_time("step", sequence=self.step)
        self.rec.set_time("episode_step", sequence=self._episode_step)
        if self.episode >= 0:
            self.rec.set_time("episode", sequence=self.episode)

    # what is logged
    def images(self, left: np.ndarray, right: np.ndarray | None = None) -> None:
        for name, img in (("left", left), ("right", right)):
            if img is not None:
                self.rec.log(f"camera/{name}", self.rr.Image(np.ascontiguousarray(img)).compress(jpeg_quality=JPEG_QUALITY))

    def voxels(self, prob: np.ndarray | None, kind: str = "predicted", threshold: float = VOXEL_THRESHOLD) -> None:
        """``kind``: ``predicted`` (probabilities) or ``ground_truth`` (0/1) → ``robot/voxels/<kind>``."""
        if prob is None:
            return
        centres, half = voxels_to_boxes(prob, self.grid, self.baseline, threshold)
        colour = PREDICTED_RGBA if kind == "predicted" else GROUND_TRUTH_RGBA
        self.rec.log(f"robot/voxels/{kind}", self.rr.Boxes3D(centers=centres, half_sizes=half, colors=colour,
                                                             fill_mode="solid"))

    def occupancy_map(self, occ: Any) -> None:
        """The scene's :class:`~stereonav.navigation.occupancy.OccupancyMap` (north up) → ``map/occupancy``."""
        self._map = occ
        img = np.where(np.asarray(occ.grid)[::-1], 60, 235).astype(np.uint8)
        self.rec.log("map/occupancy", self.rr.Image(img, color_model="L", draw_order=-10.0))

    def _map_px(self, xy: np.ndarray) -> np.ndarray:
        occ = self._map
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        rows = np.asarray(occ.grid).shape[0]
        u = (xy[:, 0] - occ.origin[0]) / occ.resolution
        v = rows - (xy[:, 1] - occ.origin[1]) / occ.resolution
        return np.stack([u, v], axis=1)

    def pose(self, pose: Sequence[float] | np.ndarray, goal: Sequence[float] | np.ndarray | None = None) -> None:
        """The robot's (x, y, yaw): appended to the path so far; on the map when there is one, else in the
        odometry view. ``goal``: (x, y) in the same frame."""
        self._path.append([float(pose[0]), float(pose[1])])
        path = np.asarray(self._path)
        if self._map is not None:
            root, pts = "map", self._map_px(path)
            radius = 1.0 / self._map.resolution * 0.05
            g = self._map_px(np.asarray(goal[:2])) if goal is not None else None
        else:
            root, pts, radius = "odometry", np.stack([-path[:, 1], -path[:, 0]], axis=1), 0.02
            g = np.array([[-goal[1], -goal[0]]]) if goal is not None else None
        self.rec.log(f"{root}/path", self.rr.LineStrips2D([pts], colors=(30, 110, 230), radii=radius))
        self.rec.log(f"{root}/robot", self.rr.Points2D(pts[-1:], colors=(20, 160, 20), radii=3 * radius))
        if g is not None:
            self.rec.log(f"{root}/goal", self.rr.Points2D(g, colors=(220, 40, 40), radii=4 * radius))

    def command(self, action: Sequence[float] | np.ndarray) -> None:
        """``(v, ω)`` → ``commands/v`` (m/s) and ``commands/omega`` (rad/s)."""
        self.rec.log("commands/v", self.rr.Scalars(float(action[0])))
        self.rec.log("commands/omega", self.rr.Scalars(float(action[1])))

    def text(self, message: str, level: str = "INFO") -> None:
        self.rec.log("log", self.rr.TextLog(message, level=level))

    # sim helpers
    def sim_step(self, step: int, obs: dict, info: dict, env: Any = None, predicted: np.ndarray | None = None) -> None:
        """One simulated step (an ``on_step`` hook's arguments): images, voxels, map, path, goal."""
        from stereonav import constants as K

        self.advance(step)
        if step == 0 and env is not None:
            self.occupancy_map(env.occupancy_map)
        self.images(obs[K.LEFT], obs.get(K.RIGHT))
        self.voxels(predicted, "predicted")
        if K.VOXELS in obs:
            self.voxels(obs[K.VOXELS], "ground_truth")
        self.pose(info["pose"], info.get("goal_xy"))
        if "distance_to_goal" in info:
            self.rec.log("metrics/distance_to_goal", self.rr.Scalars(float(info["distance_to_goal"])))

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()

    def __enter__(self) -> RerunLogger:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def predicted_voxels(agent: Any, obs: dict) -> np.ndarray | None:
    """The (n, n, n) occupancy probabilities a learned agent's model predicts from ``obs`` (None if it predicts none)."""
    model = getattr(agent, "model", None)
    if model is None or not hasattr(model, "predict_voxels") or not hasattr(agent, "batch"):
        return None
    # gt-grid's policy reads ground truth: nothing predicted (an oracle guide's ground truth is the guide's alone)
    if getattr(agent, "needs_voxels", "voxels" in getattr(agent, "needs", ())):
        return None
    import torch

    with torch.inference_mode():
        levels = model.predict_voxels(agent.batch(obs), only_finest=True)
    return levels[max(levels)][0].float().cpu().numpy()


def entity_paths(path: str | Path) -> list[str]:
    """The entity paths of a recording (read back with ``rerun.chunk.RrdReader``)."""
    import_rerun()
    from rerun.chunk import RrdReader

    return sorted(RrdReader(str(path)).stream().collect().schema().entity_paths())


__all__ = ["RerunLogger", "entity_paths", "import_rerun", "predicted_voxels", "voxels_to_boxes"]
