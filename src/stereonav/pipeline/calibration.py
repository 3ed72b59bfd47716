"""A real stereo camera's calibration, from an OpenCV / ROS ``camera_info``-style YAML (docs/deploy.md).

Two layouts are read, in either letter case of the ROS message fields:

- the calibration file of ROS's ``camera_calibration`` (OpenCV style): ``image_width``,
  ``image_height``, ``camera_matrix: {rows: 3, cols: 3, data: [...]}`` and, for the stereo
  baseline, a ``baseline`` in metres or the right camera's ``projection_matrix`` (3×4, with
  ``P[0,3] = -fx·B``, the ROS convention);
- a ``sensor_msgs/CameraInfo`` message as ``ros2 topic echo`` prints it: ``width``, ``height``,
  ``k: [...]`` (or ``K``) and ``p: [...]`` (or ``P``), plain lists.

The images are rectified, so the intrinsics are the projection matrix's where there is one (its
left 3×3 block holds the rectified camera) and the camera matrix's otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from stereonav.errors import CalibrationError


@dataclass(frozen=True)
class StereoCalibration:
    """A rectified stereo pair's intrinsics (pixels) and baseline (metres)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    baseline: float

    @property
    def hfov_deg(self) -> float:
        """Horizontal field of view, degrees: ``2 atan(W / (2 fx))``."""
        return math.degrees(2.0 * math.atan(self.width / (2.0 * self.fx)))

    def to_yaml(self) -> str:
        """The OpenCV-style calibration file of this camera (``camera_matrix`` + ``baseline``)."""
        k = [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]
        p = [self.fx, 0.0, self.cx, -self.fx * self.baseline, 0.0, self.fy, self.cy, 0.0, 0.0, 0.0, 1.0, 0.0]
        fmt = ", ".join
        return (f"image_width: {self.width}\nimage_height: {self.height}\n"
                f"camera_matrix:\n  rows: 3\n  cols: 3\n  data: [{fmt(repr(float(v)) for v in k)}]\n"
                f"projection_matrix:\n  rows: 3\n  cols: 4\n  data: [{fmt(repr(float(v)) for v in p)}]\n"
                f"baseline: {float(self.baseline)!r}\n")


def _key(doc: dict, *names: str) -> tuple[str, Any] | None:
    for name in names:
        if name in doc and doc[name] is not None:
            return name, doc[name]
    return None


def _matrix(where: str, name: str, value: Any, rows: int, cols: int) -> np.ndarray:
    """``{rows, cols, data}`` or a plain list → a (rows, cols) float array, or a clear error."""
    data = value
    if isinstance(value, dict):
        if "data" not in value:
            raise CalibrationError(f"{where}: {name} has no 'data' (expected {{rows: {rows}, cols: {cols}, data: [...]}})")
        r, c = value.get("rows", rows), value.get("cols", cols)
        if (r, c) != (rows, cols):
            raise CalibrationError(f"{where}: {name} is {r}x{c}, expected {rows}x{cols}")
        data = value["data"]
    try:
        arr = np.asarray(data, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise CalibrationError(f"{where}: {name} is malformed: expected {rows * cols} numbers, got {data!r}") from exc
    if arr.size != rows * cols:
        raise CalibrationError(f"{where}: {name} has {arr.size} numbers, expected {rows * cols} ({rows}x{cols})")
    if not np.all(np.isfinite(arr)):
        raise CalibrationError(f"{where}: {name} holds a non-finite number")
    return arr.reshape(rows, cols)


def _positive_int(where: str, name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or value != int(value) or value <= 0:
        raise CalibrationError(f"{where}: {name} must be a positive whole number of pixels, got {value!r}")
    return int(value)


def parse_calibration(doc: Any, where: str = "calibration") -> StereoCalibration:
    """A calibration from a parsed YAML mapping (``where`` names it in the errors)."""
    if not isinstance(doc, dict):
        raise CalibrationError(f"{where}: expected a YAML mapping of calibration keys, got {type(doc).__name__}")
    width = _key(doc, "image_width", "width")
    height = _key(doc, "image_height", "height")
    for found, names in ((width, "image_width (or width)"), (height, "image_height (or height)")):
        if found is None:
            raise CalibrationError(f"{where}: missing key {names}")
    assert width is not None and height is not None
    w, h = _positive_int(where, width[0], width[1]), _positive_int(where, height[0], height[1])
    k_entry = _key(doc, "camera_matrix", "K", "k")
    p_entry = _key(doc, "projection_matrix", "P", "p")
    if k_entry is None and p_entry is None:
        raise CalibrationError(f"{where}: missing key camera_matrix (or K / k), and no projection_matrix (or P / p)")
    K = _matrix(where, k_entry[0], k_entry[1], 3, 3) if k_entry is not None else None
    P = _matrix(where, p_entry[0], p_entry[1], 3, 4) if p_entry is not None else None
    intr = P[:, :3] if P is not None and P[0, 0] > 0 else K
    if intr is None:
        raise CalibrationError(f"{where}: {p_entry[0] if p_entry else 'projection_matrix'} has fx <= 0")
    fx, fy, cx, cy = float(intr[0, 0]), float(intr[1, 1]), float(intr[0, 2]), float(intr[1, 2])
    if fx <= 0 or fy <= 0:
        raise CalibrationError(f"{where}: the focal lengths must be positive, got fx={fx}, fy={fy}")
    b_entry = _key(doc, "baseline")
    if b_entry is not None:
        try:
            baseline = float(b_entry[1])
        except (TypeError, ValueError) as exc:
            raise CalibrationError(f"{where}: baseline must be a number of metres, got {b_entry[1]!r}") from exc
    elif P is not None and P[0, 3] != 0.0:
        baseline = -float(P[0, 3]) / float(P[0, 0])  # ROS: the right camera's P[0,3] = -fx·B
    else:
        raise CalibrationError(f"{where}: missing key baseline (metres); or give the right camera's projection_matrix, "
                               "whose P[0,3] = -fx·B" + (" (this one's P[0,3] is 0: the left camera's)" if P is not None else ""))
    if not (math.isfinite(baseline) and baseline > 0):
        raise CalibrationError(f"{where}: the baseline must be positive metres, got {baseline}")
    return StereoCalibration(w, h, fx, fy, cx, cy, baseline)


def load_calibration(path: str | Path) -> StereoCalibration:
    """Read a camera_info-style YAML (module docstring) into a :class:`StereoCalibration`."""
    import yaml

    path = Path(path)
    if not path.is_file():
        raise CalibrationError(f"calibration file not found: {path}")
    text = path.read_text()
    if text.startswith("%YAML"):  # OpenCV's FileStorage header, which PyYAML's safe loader refuses
        text = "\n".join(line for line in text.splitlines() if not line.startswith("%YAML"))
    text = text.replace("!!opencv-matrix", "")  # OpenCV's tag on its matrices: plain {rows, cols, data}
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise CalibrationError(f"{path} is not valid YAML: {str(exc).splitlines()[0]}") from exc
    return parse_calibration(doc, where=str(path))
