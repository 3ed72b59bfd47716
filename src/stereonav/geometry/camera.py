"""The ZED-like stereo camera: a rectified, level pinhole pair.

Conventions (docs/conventions.md, docs/world.md): native 672×376, horizontal FOV 90°, baseline 0.12 m, optical centre
0.5 m above the floor, looking along the robot's heading. The left camera is the reference;
the rig is centred on the robot's axis, so the left camera sits ``baseline / 2`` to the left
of the robot centre and the right camera as far to the right.

Camera frame (OpenCV): x right, y down, z forward (metres).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

DEFAULT_RESOLUTION: tuple[int, int] = (336, 188)
"""Width, height in pixels of the default camera: half the ZED's native 672×376 (the CPU budget)."""


@dataclass(frozen=True)
class CameraSpec:
    """A rectified stereo pair with square pixels and the principal point at the image centre."""

    width: int = DEFAULT_RESOLUTION[0]
    """Image width in pixels."""
    height: int = DEFAULT_RESOLUTION[1]
    """Image height in pixels."""
    hfov_deg: float = 90.0
    """Horizontal field of view, degrees."""
    baseline: float = 0.12
    """Distance between the two optical centres, metres."""
    mount_height: float = 0.5
    """Height of the optical centres above the floor, metres."""
    znear: float = 0.05
    """Near clipping distance, metres."""
    zfar: float = 20.0
    """Far clipping distance, metres (depth beyond reads as zfar)."""

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ValueError(f"camera resolution {self.width}x{self.height} is too small (min 8x8)")
        if not 1.0 < self.hfov_deg < 179.0:
            raise ValueError(f"hfov_deg must be in (1, 179), got {self.hfov_deg}")

    @property
    def resolution(self) -> tuple[int, int]:
        return (self.width, self.height)

    @property
    def fx(self) -> float:
        """Focal length in pixels: ``W / (2 tan(hfov / 2))``."""
        return self.width / (2.0 * math.tan(math.radians(self.hfov_deg) / 2.0))

    @property
    def fy(self) -> float:
        return self.fx  # square pixels

    @property
    def cx(self) -> float:
        return (self.width - 1) / 2.0

    @property
    def cy(self) -> float:
        return (self.height - 1) / 2.0

    @property
    def vfov_deg(self) -> float:
        """Vertical field of view implied by square pixels (MuJoCo's camera ``fovy``)."""
        return math.degrees(2.0 * math.atan(self.height / (2.0 * self.fy)))

    @property
    def intrinsics(self) -> np.ndarray:
        """The 3×3 pinhole matrix K."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def disparity_from_depth(self, depth):
        """Disparity in pixels of a point at ``depth`` metres: ``d = fx · B / z``."""
        return self.fx * self.baseline / depth

    def depth_from_disparity(self, disparity):
        """Inverse of :meth:`disparity_from_depth`; zero or negative disparity gives ``inf``."""
        disparity = np.asarray(disparity, dtype=np.float64)
        with np.errstate(divide="ignore"):
            return np.where(disparity > 0, self.fx * self.baseline / np.maximum(disparity, 1e-12), np.inf)

    def with_resolution(self, width: int, height: int) -> CameraSpec:
        return CameraSpec(width, height, self.hfov_deg, self.baseline, self.mount_height, self.znear, self.zfar)

    def to_dict(self) -> dict:
        return {
            "width": self.width,
            "height": self.height,
            "hfov_deg": self.hfov_deg,
            "baseline": self.baseline,
            "mount_height": self.mount_height,
            "znear": self.znear,
            "zfar": self.zfar,
            "fx": self.fx,
            "fy": self.fy,
            "cx": self.cx,
            "cy": self.cy,
        }

    @classmethod
    def from_dict(cls, d: dict) -> CameraSpec:
        keys = ("width", "height", "hfov_deg", "baseline", "mount_height", "znear", "zfar")
        return cls(**{k: d[k] for k in keys if k in d})
