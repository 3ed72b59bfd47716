"""Classical stereo: OpenCV semi-global block matching → disparity → depth → voxels (no learning).

The classical baseline the paper discusses: ``cv2.StereoSGBM`` (3-way mode) on the rectified
pair, disparity → depth ``z = f·B / (d + doffs)`` (``doffs`` = 0 for our rig whose principal
points coincide; Middlebury pairs have one), back-projection of the valid pixels and binning
into the same :class:`GridSpec` as the ground truth (floor band excluded).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec, left_pixel, voxelize_points


@dataclass
class SGBMParams:
    """OpenCV StereoSGBM settings; ``None`` penalties take OpenCV's recommended 8·3·b² and 32·3·b²."""

    num_disparities: int = 64
    """Search range in pixels (multiple of 16); 64 at 336 px wide reaches z = fx·B/64 ≈ 0.3 m."""
    block_size: int = 5
    min_disparity: int = 0
    p1: int | None = None
    p2: int | None = None
    uniqueness_ratio: int = 10
    speckle_window_size: int = 100
    speckle_range: int = 2
    disp12_max_diff: int = 1
    pre_filter_cap: int = 63
    mode: str = "sgbm_3way"
    """``sgbm`` (5 paths), ``sgbm_3way`` (faster) or ``hh`` (full 8 paths)."""

    def __post_init__(self) -> None:
        if self.num_disparities <= 0 or self.num_disparities % 16:
            raise ValueError(f"num_disparities must be a positive multiple of 16, got {self.num_disparities}")
        if self.block_size < 1 or self.block_size % 2 == 0:
            raise ValueError(f"block_size must be odd and positive, got {self.block_size}")
        if self.mode not in ("sgbm", "sgbm_3way", "hh"):
            raise ValueError(f"mode must be sgbm, sgbm_3way or hh, got {self.mode!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def for_camera(cls, camera: CameraSpec, min_depth: float = 0.3, **kwargs) -> SGBMParams:
        """Enough disparity range to see down to ``min_depth`` metres with this camera."""
        d = camera.fx * camera.baseline / min_depth
        return cls(num_disparities=max(16, int(np.ceil(d / 16.0)) * 16), **kwargs)


def _matcher(params: SGBMParams):
    import cv2

    b = params.block_size
    mode = {"sgbm": cv2.STEREO_SGBM_MODE_SGBM, "sgbm_3way": cv2.STEREO_SGBM_MODE_SGBM_3WAY, "hh": cv2.STEREO_SGBM_MODE_HH}
    return cv2.StereoSGBM_create(  # type: ignore[attr-defined]  # OpenCV's stubs list only StereoSGBM.create
        minDisparity=params.min_disparity,
        numDisparities=params.num_disparities,
        blockSize=b,
        P1=params.p1 if params.p1 is not None else 8 * 3 * b * b,
        P2=params.p2 if params.p2 is not None else 32 * 3 * b * b,
        disp12MaxDiff=params.disp12_max_diff,
        preFilterCap=params.pre_filter_cap,
        uniquenessRatio=params.uniqueness_ratio,
        speckleWindowSize=params.speckle_window_size,
        speckleRange=params.speckle_range,
        mode=mode[params.mode],
    )


def sgbm_disparity(left: np.ndarray, right: np.ndarray, params: SGBMParams | None = None) -> np.ndarray:
    """Disparity (H, W) float32 in pixels of the left image; NaN where SGBM found no match.

    ``left``/``right``: rectified (H, W, 3) or (H, W) uint8 images of the same size.
    """
    params = params or SGBMParams()
    left, right = np.asarray(left), np.asarray(right)
    if left.shape != right.shape:
        raise ValueError(f"left {left.shape} and right {right.shape} images differ in shape")
    if left.ndim not in (2, 3) or (left.ndim == 3 and left.shape[2] != 3):
        raise ValueError(f"images must be (H, W) or (H, W, 3), got shape {left.shape}")
    if left.dtype != np.uint8 or right.dtype != np.uint8:
        raise TypeError(f"images must be uint8, got {left.dtype} and {right.dtype}")
    raw = _matcher(params).compute(np.ascontiguousarray(left), np.ascontiguousarray(right))  # int16, 1/16 px
    disp = raw.astype(np.float32) / 16.0
    disp[raw <= (params.min_disparity - 1) * 16] = np.nan
    disp[disp <= 0] = np.nan
    return disp


def disparity_to_depth(disparity: np.ndarray, focal: float, baseline: float, doffs: float = 0.0) -> np.ndarray:
    """Depth ``f·B / (d + doffs)`` in the baseline's unit; non-finite or non-positive → ``inf``."""
    d = np.asarray(disparity, dtype=np.float64) + doffs
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.where(np.isfinite(d) & (d > 0), focal * baseline / np.where(d > 0, d, 1.0), np.inf)
    return depth


def backproject_depth(depth: np.ndarray, fx: float, fy: float, cx: float, cy: float, mount_height: float,
                      max_depth: float = np.inf) -> np.ndarray:
    """Grid-frame points (N, 3) — x left, y up from the floor, z forward — of the finite pixels of ``depth``.

    The same transform as :func:`stereonav.geometry.grid.depth_to_points`, for any pinhole
    (Middlebury's principal point is not at the image centre).
    """
    v, u = np.nonzero(np.isfinite(depth) & (depth > 0) & (depth < max_depth))
    z = depth[v, u]
    x_cam = (u - cx) * z / fx
    y_cam = (v - cy) * z / fy
    return np.stack([-x_cam, mount_height - y_cam, z], axis=1)


def sgbm_voxels(left: np.ndarray, right: np.ndarray, camera: CameraSpec, grid: GridSpec,
                params: SGBMParams | None = None) -> np.ndarray:
    """Occupancy (n, n, n) uint8 from a stereo pair of our rig: SGBM → depth → points → grid."""
    if left.shape[:2] != (camera.height, camera.width):
        raise ValueError(f"images are {left.shape[1]}x{left.shape[0]} but the camera is {camera.width}x{camera.height}")
    params = params or SGBMParams.for_camera(camera)
    return disparity_voxels(sgbm_disparity(left, right, params), camera, grid)


def disparity_voxels(disparity: np.ndarray, camera: CameraSpec, grid: GridSpec) -> np.ndarray:
    """Occupancy (n, n, n) uint8 from a left-image disparity (H, W) of our rig, NaN where unmatched."""
    depth = disparity_to_depth(disparity, camera.fx, camera.baseline)
    points = backproject_depth(depth, camera.fx, camera.fy, camera.cx, camera.cy, camera.mount_height, camera.zfar)
    return voxelize_points(points, grid)


SEEN_THROUGH_MARGIN_PX = 1.0
"""Pixels by which SGBM's surface must lie beyond a voxel's back face for the voxel to count as seen
through (:func:`seen_through`); about one pixel of SGBM's error on our scenes' textured surfaces."""
SEEN_THROUGH_MIN_VOTES = 5
"""Of the 3×3 sample pixels over a voxel's footprint, how many must see past it (a majority)."""


def seen_through(voxels: np.ndarray, disparity: np.ndarray, camera: CameraSpec, grid: GridSpec,
                 margin_px: float = SEEN_THROUGH_MARGIN_PX, min_votes: int = SEEN_THROUGH_MIN_VOTES) -> np.ndarray:
    """(n, n, n) bool: the occupied ``voxels`` that SGBM's ``disparity`` sees past (free-space evidence).

    Each occupied voxel's centre is projected into the left image, and 3×3 sample pixels are spread
    over ⅔ of its footprint (half-width ``s·fx / 2z`` px for a voxel of side ``s`` at depth ``z``).
    A sample sees past the voxel when SGBM matched it (finite disparity) at a disparity below that
    of the voxel's back face, ``fx·B / (z + s/2)``, by more than ``margin_px``: the surface SGBM
    sees there lies behind the voxel, so the line of sight runs through it. A voxel is seen through
    when at least ``min_votes`` of its 9 samples see past it. Samples SGBM left unmatched
    (textureless surfaces), outside the image, or that see a surface at or in front of the voxel
    never vote: the test only removes voxels that the stereo pair shows to be empty, never adds
    any, and keeps everything where SGBM has no evidence.
    """
    vox = np.asarray(voxels)
    if vox.shape != grid.shape:
        raise ValueError(f"voxels have shape {vox.shape}, expected {grid.shape}")
    disp = np.asarray(disparity, dtype=np.float64)
    if disp.shape != (camera.height, camera.width):
        raise ValueError(f"disparity has shape {disp.shape}, expected (H, W) = ({camera.height}, {camera.width})")
    if not 1 <= min_votes <= 9:
        raise ValueError(f"min_votes must be in 1..9, got {min_votes}")
    ix, iy, iz = np.nonzero(vox)
    s = grid.voxel_size
    x, y, z = grid.voxel_centre(ix, iy, iz)  # (3, N): x left, y up, z forward
    u, v = left_pixel(x, y, z, camera)
    spread = (2.0 / 3.0) * 0.5 * s * camera.fx / z
    back = camera.fx * camera.baseline / (z + s / 2) - margin_px
    votes = np.zeros(len(ix), dtype=np.int64)
    for du in (-1, 0, 1):
        for dv in (-1, 0, 1):
            uu = np.rint(u + du * spread).astype(np.int64)
            vv = np.rint(v + dv * spread).astype(np.int64)
            inside = (uu >= 0) & (uu < camera.width) & (vv >= 0) & (vv < camera.height)
            d = np.full(len(ix), np.nan)
            d[inside] = disp[vv[inside], uu[inside]]
            votes += np.isfinite(d) & (d < back)
    out = np.zeros(grid.shape, dtype=bool)
    hit = votes >= min_votes
    out[ix[hit], iy[hit], iz[hit]] = True
    return out


def disparity_errors(pred: np.ndarray, gt: np.ndarray, bad_threshold: float = 2.0) -> dict[str, float]:
    """Stereo metrics on the pixels with finite ground truth.

    ``epe``: mean |d̂ − d| over pixels where both are valid; ``bad``: fraction of those with error
    above ``bad_threshold`` px; ``density``: fraction of ground-truth pixels with a prediction;
    ``bad_all``: like ``bad`` but counting missing predictions as bad (the Middlebury convention).
    """
    pred, gt = np.asarray(pred, dtype=np.float64), np.asarray(gt, dtype=np.float64)
    if pred.shape != gt.shape:
        raise ValueError(f"prediction {pred.shape} and ground truth {gt.shape} differ in shape")
    has_gt = np.isfinite(gt)
    both = has_gt & np.isfinite(pred)
    if not both.any():
        raise ValueError("no pixel has both a prediction and a ground-truth disparity")
    err = np.abs(pred[both] - gt[both])
    n_gt = int(has_gt.sum())
    bad = err > bad_threshold
    return {
        "epe": float(err.mean()),
        "bad": float(bad.mean()),
        "density": float(both.sum() / n_gt),
        "bad_all": float((bad.sum() + (n_gt - both.sum())) / n_gt),
    }


@dataclass(frozen=True)
class MiddleburyPair:
    """A real rectified pair with ground truth (Middlebury 2014 "Motorcycle", ¼ scale, from scikit-image)."""

    left: np.ndarray  # (500, 741, 3) uint8
    right: np.ndarray
    disparity: np.ndarray  # (500, 741) float32 px, NaN = no ground truth
    focal: float = 994.978
    cx: float = 311.193
    cy: float = 254.877
    doffs: float = 31.086
    """x-offset of the principal points (px): depth = f·B / (d + doffs)."""
    baseline: float = 0.193001


def middlebury_motorcycle() -> MiddleburyPair:
    """The pair ``skimage.data.stereo_motorcycle()`` ships, with its calibration (from its docstring)."""
    from skimage.data import stereo_motorcycle

    left, right, disp = stereo_motorcycle()
    disp = np.where(np.isfinite(disp), disp, np.nan).astype(np.float32)
    return MiddleburyPair(left, right, disp)


def middlebury_voxels(pair: MiddleburyPair, disparity: np.ndarray, grid: GridSpec,
                      mount_height: float = 1.2) -> np.ndarray:
    """Back-project a disparity map of the Middlebury pair into ``grid`` (camera ``mount_height`` m up)."""
    depth = disparity_to_depth(disparity, pair.focal, pair.baseline, pair.doffs)
    points = backproject_depth(depth, pair.focal, pair.focal, pair.cx, pair.cy, mount_height)
    return voxelize_points(points, grid)
