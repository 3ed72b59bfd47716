"""``Navigator``: a trained agent driven by real stereo pairs, a goal and wheel odometry (docs/deploy.md).

::

    nav = Navigator.from_checkpoint("shipped", calibration=load_calibration("zed.yaml"))
    nav.reset()
    v, omega = nav.step(left, right, goal=(3.0, 1.0), odometry=(x, y, yaw))

The goal is a point (x, y) in metres in the frame of the start pose (x forward, y left), the
odometry the robot's (x, y, yaw) in that same frame. Each step turns them into the robot-frame
point goal ``(d, cos θ, sin θ)`` the policies read, and hands the odometry on as ``info["pose"]``
(the waypoint-guided policies map with it).

Images from another camera are resampled where that is exact (same aspect ratio and horizontal
field of view, principal point at the centre, same baseline) and refused otherwise, with the
mismatch named. The first pair after :meth:`Navigator.reset` is checked for rectification
(ORB matches between left and right should lie on the same rows); a pair that is not gets an
:class:`UnrectifiedPairWarning`.
"""

from __future__ import annotations

import warnings
from pathlib import Path
from typing import Any

import numpy as np

from stereonav.constants import GOAL, LEFT, RIGHT, VOXELS
from stereonav.errors import CalibrationError, StereoNavError
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.frames import goal_in_robot_frame
from stereonav.pipeline.calibration import StereoCalibration

FOCAL_TOLERANCE = 0.01
"""Relative difference of the (scaled) focal length, and of the baseline, taken as the same camera."""
PRINCIPAL_POINT_TOLERANCE_PX = 2.0
"""How far (in the model's pixels, after scaling) the principal point may sit from the image centre."""
ASPECT_TOLERANCE_PX = 0.5
"""How far the scaled image height may be from the model's (rounding)."""
RECTIFICATION_MAX_DY_PX = 1.5
"""Median vertical offset of left/right feature matches above which a pair is not rectified."""
RECTIFICATION_MIN_MATCHES = 20
"""Fewer matches than this and the rectification check says nothing."""


class UnrectifiedPairWarning(UserWarning):
    """The left and right images' features do not lie on the same rows: the pair is not rectified."""


def rectification_offset(left: np.ndarray, right: np.ndarray, n_features: int = 1000) -> tuple[float, int]:
    """``(median |Δy| in px, number of matches)`` of ORB features matched between left and right.

    Brute-force Hamming matching with cross-check; a rectified pair's matches lie on the same row
    (|Δy| ≈ 0), whatever their disparity. The median ignores the few wrong matches.
    """
    import cv2

    orb = cv2.ORB.create(nfeatures=n_features)
    gray = [cv2.cvtColor(np.ascontiguousarray(img), cv2.COLOR_RGB2GRAY) for img in (left, right)]
    kl, dl = orb.detectAndCompute(gray[0], None)
    kr, dr = orb.detectAndCompute(gray[1], None)
    if dl is None or dr is None or len(kl) == 0 or len(kr) == 0:
        return 0.0, 0
    matches = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(dl, dr)
    if not matches:
        return 0.0, 0
    dy = np.array([abs(kl[m.queryIdx].pt[1] - kr[m.trainIdx].pt[1]) for m in matches])
    return float(np.median(dy)), len(matches)


def camera_mismatch(calib: StereoCalibration, model: CameraSpec) -> list[str]:
    """What keeps ``calib``'s images from being resampled exactly to ``model``'s camera (empty: nothing).

    Resampling by ``s = W_model / W`` is exact when the aspect ratio matches (``H·s ≈ H_model``),
    the scaled focal length is the model's (the same horizontal field of view), the principal
    point is at the image centre and the pixels are square. The baseline cannot be resampled:
    disparity is ``fx·B / z``, so another baseline means other disparities at every depth.
    """
    s = model.width / calib.width
    problems = []
    if abs(calib.height * s - model.height) > ASPECT_TOLERANCE_PX:
        problems.append(f"aspect ratio: yours {calib.width}x{calib.height} ({calib.width / calib.height:.3f}) vs the "
                        f"model's {model.width}x{model.height} ({model.width / model.height:.3f})")
    if abs(calib.fx * s - model.fx) > FOCAL_TOLERANCE * model.fx:
        problems.append(f"horizontal field of view: yours {calib.hfov_deg:.1f}° (focal length fx {calib.fx:.1f} px at "
                        f"{calib.width} px wide) vs the model's {model.hfov_deg:.1f}° (fx {model.fx:.1f} px at "
                        f"{model.width} px)")
    if abs(calib.fy - calib.fx) > FOCAL_TOLERANCE * calib.fx:
        problems.append(f"pixels not square: yours fx {calib.fx:.1f} px, fy {calib.fy:.1f} px; the model's are square")
    centre = ((calib.width - 1) / 2.0, (calib.height - 1) / 2.0)
    off = ((calib.cx - centre[0]) * s, (calib.cy - centre[1]) * s)
    if max(abs(off[0]), abs(off[1])) > PRINCIPAL_POINT_TOLERANCE_PX:
        problems.append(f"principal point: yours ({calib.cx:.1f}, {calib.cy:.1f}) px, {off[0]:+.1f}, {off[1]:+.1f} px "
                        f"from the image centre ({centre[0]:.1f}, {centre[1]:.1f}) at the model's scale; the model "
                        f"assumes the centre (within {PRINCIPAL_POINT_TOLERANCE_PX:g} px)")
    if abs(calib.baseline - model.baseline) > FOCAL_TOLERANCE * model.baseline:
        problems.append(f"baseline: yours {calib.baseline:.4f} m vs the model's {model.baseline:.4f} m (disparity scales "
                        "with it, so no resampling makes up for it; within 1 % is accepted)")
    return problems


class Navigator:
    """A learned agent behind a deployment API: stereo pair + goal + odometry → ``(v, ω)``."""

    def __init__(self, agent: Any, calibration: StereoCalibration | None = None, source: str = ""):
        """``agent``: a :class:`~stereonav.policy.agent.LearnedAgent` (see :meth:`from_checkpoint`);
        ``calibration``: the real camera's, checked against ``agent.camera`` (None: the images come
        from the model's camera, at its resolution or resampled from the same aspect ratio)."""
        if VOXELS in getattr(agent, "observes", ()):
            raise StereoNavError(f"{source or agent.method}: the {agent.method} method reads ground-truth voxels, which "
                                 "only the simulator has; it cannot be deployed on real stereo pairs")
        self.agent = agent
        self.camera: CameraSpec = agent.camera
        self.calibration = calibration
        if calibration is not None:
            problems = camera_mismatch(calibration, self.camera)
            if problems:
                raise CalibrationError("the images do not match the model's camera and cannot be resampled exactly to "
                                       "it: " + "; ".join(problems))
        self._pose = np.zeros(3)
        self._check_rectification = True
        self._last_obs: dict[str, np.ndarray] | None = None
        self._last_voxels: np.ndarray | None = None
        self.reset()

    @classmethod
    def from_checkpoint(cls, path: str | Path = "shipped", calibration: StereoCalibration | str | Path | None = None,
                        runtime: str = "torch") -> Navigator:
        """The agent of a checkpoint (``"shipped"``: the SNN shipped in the package), its method read
        from the checkpoint; ``runtime``: ``torch`` | ``onnx`` | ``openvino`` (``stereonav.pipeline.agents.RUNTIMES``);
        ``calibration``: a :class:`StereoCalibration` or the path of its YAML."""
        from stereonav.methods import get_method
        from stereonav.pipeline.agents import make_agent, shipped_checkpoint
        from stereonav.pipeline.calibration import load_calibration

        ckpt = shipped_checkpoint("snn") if str(path) == "shipped" else Path(path)
        method = _checkpoint_method(ckpt)
        if VOXELS in get_method(method).observes:
            raise StereoNavError(f"{ckpt} is a {method} checkpoint: {method} reads ground-truth voxels, which only the "
                                 "simulator has, so it cannot be deployed on real stereo pairs")
        if calibration is not None and not isinstance(calibration, StereoCalibration):
            calibration = load_calibration(calibration)
        agent = make_agent(method, ckpt, runtime=runtime)
        return cls(agent, calibration, source=str(ckpt))

    @property
    def method(self) -> str:
        return str(self.agent.method)

    def reset(self, odometry=(0.0, 0.0, 0.0)) -> None:
        """A new run from here: ``odometry`` is the robot's (x, y, yaw) in the start frame (the origin by default)."""
        self._pose = _pose(odometry)
        self.agent.reset({"pose": self._pose.copy()})
        self._check_rectification = True
        self._last_obs, self._last_voxels = None, None

    def _checked(self, left, right) -> tuple[np.ndarray, np.ndarray]:
        """The pair as arrays of the calibration's size (or the model's aspect ratio), or a clear error."""
        imgs = []
        for name, img in (("left", left), ("right", right)):
            img = np.asarray(img)
            if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
                raise StereoNavError(f"the {name} image must be uint8 (H, W, 3) RGB, got {img.dtype} {img.shape}")
            imgs.append(img)
        if imgs[0].shape != imgs[1].shape:
            raise StereoNavError(f"the left and right images differ in size: {imgs[0].shape} vs {imgs[1].shape}")
        h, w = imgs[0].shape[:2]
        cal = self.calibration
        if cal is not None and (w, h) != (cal.width, cal.height):
            raise CalibrationError(f"the images are {w}x{h}, the calibration's {cal.width}x{cal.height}")
        if cal is None and abs(h * self.camera.width / w - self.camera.height) > ASPECT_TOLERANCE_PX:
            raise CalibrationError(f"the images are {w}x{h}, the model's camera {self.camera.width}x{self.camera.height} "
                                   "(another aspect ratio): pass the camera's calibration, or crop to the model's aspect")
        return imgs[0], imgs[1]

    def _resampled(self, left: np.ndarray, right: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The (checked) pair at the model's resolution: INTER_AREA, exact for a camera that only differs in size."""
        import cv2

        imgs = [left, right]
        if left.shape[:2] != (self.camera.height, self.camera.width):
            imgs = [cv2.resize(img, self.camera.resolution, interpolation=cv2.INTER_AREA) for img in imgs]
        return imgs[0], imgs[1]

    def step(self, left, right, goal, odometry=None, with_voxels: bool = False) -> tuple[float, float]:
        """One control step: ``(v, ω)`` in m/s and rad/s.

        ``left`` / ``right``: uint8 (H, W, 3) rectified RGB; ``goal``: (x, y) metres in the start
        frame; ``odometry``: (x, y, yaw) in the start frame (None: the last one, standing still).
        ``with_voxels``: also compute :attr:`last_voxels` now.
        """
        left, right = self._checked(left, right)
        if self._check_rectification:
            self._check_rectification = False
            dy, n = rectification_offset(left, right)
            if n >= RECTIFICATION_MIN_MATCHES and dy > RECTIFICATION_MAX_DY_PX:
                warnings.warn(f"the stereo pair looks unrectified: its {n} left/right feature matches are a median "
                              f"{dy:.1f} px apart vertically (a rectified pair's lie on the same rows, "
                              f"< {RECTIFICATION_MAX_DY_PX:g} px); rectify the images first",
                              UnrectifiedPairWarning, stacklevel=2)
        left, right = self._resampled(left, right)
        if odometry is not None:
            self._pose = _pose(odometry)
        g = np.asarray(goal, dtype=np.float64).reshape(-1)
        if g.shape != (2,) or not np.all(np.isfinite(g)):
            raise StereoNavError(f"the goal is a point (x, y) in metres, got {goal!r}")
        obs = {LEFT: left, RIGHT: right, GOAL: goal_in_robot_frame(self._pose, g)}
        vw = self.agent.act(obs, {"pose": self._pose.copy()})
        self._last_obs, self._last_voxels = obs, None
        if with_voxels:
            _ = self.last_voxels
        return float(vw[0]), float(vw[1])

    @property
    def last_voxels(self) -> np.ndarray | None:
        """The occupancy probabilities (n, n, n) [x, y, z] the model predicts from the last pair
        (None before a step, or for a model that predicts none); computed on first access."""
        if self._last_voxels is None and self._last_obs is not None:
            model = self.agent.model
            if not hasattr(model, "predict_voxels"):
                return None
            import torch

            with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16,
                                                        enabled=bool(getattr(self.agent, "bf16", False))):
                levels = model.predict_voxels(self.agent.batch(self._last_obs), only_finest=True)
            self._last_voxels = levels[max(levels)][0].float().cpu().numpy()
        return self._last_voxels


def _pose(odometry) -> np.ndarray:
    pose = np.asarray(odometry, dtype=np.float64).reshape(-1)
    if pose.shape != (3,) or not np.all(np.isfinite(pose)):
        raise StereoNavError(f"odometry is the robot's (x, y, yaw) in the start frame, got {odometry!r}")
    return pose


def _checkpoint_method(path: Path) -> str:
    """The method of a checkpoint file, or of an ONNX export directory (its export.json)."""
    if path.is_dir() and (path / "export.json").is_file():
        import json

        return str(json.loads((path / "export.json").read_text())["method"])
    from stereonav.policy.checkpoint import read_checkpoint

    return str(read_checkpoint(path)["method"])


__all__ = ["Navigator", "UnrectifiedPairWarning", "camera_mismatch", "rectification_offset"]
