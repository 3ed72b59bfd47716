"""The deployment API on real stereo pairs (docs/deploy.md): ``stereonav.Navigator``, the
camera_info calibration, the resample-or-refuse rule, the rectification warning, and
``stereonav drive`` reproducing a simulated episode's actions from its exported frames."""

from __future__ import annotations

import csv
import warnings
from pathlib import Path

import numpy as np
import pytest
import torch

import stereonav
from stereonav.constants import GOAL, LEFT, RIGHT
from stereonav.errors import CalibrationError, StereoNavError
from stereonav.geometry.camera import CameraSpec
from stereonav.pipeline.calibration import StereoCalibration, load_calibration
from stereonav.pipeline.navigator import UnrectifiedPairWarning, camera_mismatch, rectification_offset


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """One intra-op thread: on a loaded machine without OMP_WAIT_POLICY=PASSIVE (which the CLI sets
    before torch loads, and pytest cannot) two spinning threads made each step ~10x slower."""
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture(scope="module")
def navigator():
    return stereonav.Navigator.from_checkpoint("shipped")


@pytest.fixture(scope="module")
def middlebury():
    from stereonav.perception.sgbm import middlebury_motorcycle

    return middlebury_motorcycle()


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# -- calibration files ------------------------------------------------------------------------

def test_opencv_form_with_baseline(tmp_path):
    cal = load_calibration(_write(tmp_path / "c.yaml", """\
image_width: 672
image_height: 376
camera_name: zed_left
camera_matrix:
  rows: 3
  cols: 3
  data: [336.0, 0.0, 335.5, 0.0, 336.0, 187.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}
baseline: 0.12
"""))
    assert cal == StereoCalibration(672, 376, 336.0, 336.0, 335.5, 187.5, 0.12)
    assert cal.hfov_deg == pytest.approx(90.0)
    assert camera_mismatch(cal, CameraSpec()) == []  # the model's camera at twice the size: resampled


def test_ros_projection_matrix_forms(tmp_path):
    # the calibration file of the right camera (OpenCV-style keys), baseline from P[0,3] = -fx·B
    cal = load_calibration(_write(tmp_path / "right.yaml", """\
image_width: 336
image_height: 188
camera_matrix: {rows: 3, cols: 3, data: [170, 0, 160, 0, 170, 90, 0, 0, 1]}
projection_matrix: {rows: 3, cols: 4, data: [168.0, 0, 167.5, -20.16, 0, 168.0, 93.5, 0, 0, 0, 1, 0]}
"""))
    assert (cal.fx, cal.cx, cal.cy) == (168.0, 167.5, 93.5)  # rectified: the projection matrix's intrinsics
    assert cal.baseline == pytest.approx(0.12)
    # a sensor_msgs/CameraInfo as `ros2 topic echo` prints it: plain lists, lower-case keys
    msg = load_calibration(_write(tmp_path / "info.yaml", """\
header: {frame_id: zed_right}
height: 188
width: 336
distortion_model: plumb_bob
d: [0.0, 0.0, 0.0, 0.0, 0.0]
k: [168.0, 0.0, 167.5, 0.0, 168.0, 93.5, 0.0, 0.0, 1.0]
p: [168.0, 0.0, 167.5, -20.16, 0.0, 168.0, 93.5, 0.0, 0.0, 0.0, 1.0, 0.0]
"""))
    assert msg == cal
    ros1 = load_calibration(_write(tmp_path / "ros1.yaml", "width: 336\nheight: 188\nK: [168, 0, 167.5, 0, 168, 93.5, 0, 0, 1]\n"
                                   "P: [168, 0, 167.5, -20.16, 0, 168, 93.5, 0, 0, 0, 1, 0]\n"))
    assert ros1 == cal


@pytest.mark.parametrize("text, words", [
    ("image_height: 188\ncamera_matrix: {rows: 3, cols: 3, data: [1, 0, 0, 0, 1, 0, 0, 0, 1]}\nbaseline: 0.1\n",
     "missing key image_width"),
    ("image_width: 336\nimage_height: 188\nbaseline: 0.1\n", "missing key camera_matrix"),
    ("image_width: 336\nimage_height: 188\ncamera_matrix: {rows: 3, cols: 3, data: [168, 0, 167.5, 0, 168, 93.5, 0, 0, 1]}\n",
     "missing key baseline"),
    ("image_width: 336\nimage_height: 188\ncamera_matrix: {rows: 3, cols: 3, data: [168, 0, 167.5]}\nbaseline: 0.1\n",
     "camera_matrix has 3 numbers, expected 9"),
    ("image_width: -5\nimage_height: 188\ncamera_matrix: [1, 0, 0, 0, 1, 0, 0, 0, 1]\nbaseline: 0.1\n", "image_width must be"),
    ("[not, a, mapping]\n", "expected a YAML mapping"),
])
def test_a_bad_calibration_names_the_key(tmp_path, text, words):
    with pytest.raises(CalibrationError, match=words):
        load_calibration(_write(tmp_path / "bad.yaml", text))


# -- the real Middlebury pair -----------------------------------------------------------------

def _middlebury_yaml(pair) -> str:
    h, w = pair.left.shape[:2]
    f, b, cx, cy = pair.focal, pair.baseline, pair.cx, pair.cy
    return (f"image_width: {w}\nimage_height: {h}\n"
            f"camera_matrix: {{rows: 3, cols: 3, data: [{f}, 0, {cx}, 0, {f}, {cy}, 0, 0, 1]}}\n"
            f"baseline: {b}\n")


def test_middlebury_calibration_is_refused_naming_the_mismatch(tmp_path, middlebury, navigator):
    """741×500 at f = 995 px is a 40.8° camera with its principal point off centre and a 0.193 m
    baseline; the model's is 90°, centred, 0.12 m: no resampling makes one the other."""
    cal = load_calibration(_write(tmp_path / "middlebury.yaml", _middlebury_yaml(middlebury)))
    assert (cal.width, cal.height, cal.fx, cal.baseline) == (741, 500, middlebury.focal, middlebury.baseline)
    assert cal.hfov_deg == pytest.approx(40.8, abs=0.1)
    with pytest.raises(CalibrationError) as err:
        stereonav.Navigator(navigator.agent, cal)
    text = str(err.value)
    for words in ("horizontal field of view: yours 40.8° (focal length fx 995.0 px", "the model's 90.0°",
                  "aspect ratio: yours 741x500", "baseline: yours 0.1930 m vs the model's 0.1200 m",
                  "principal point: yours (311.2, 254.9)"):
        assert words in text, text
    # and the file path form refuses the same, before building anything
    with pytest.raises(CalibrationError, match="field of view"):
        stereonav.Navigator.from_checkpoint("shipped", calibration=tmp_path / "middlebury.yaml")


def test_a_camera_that_only_differs_in_size_is_resampled(navigator):
    cam = navigator.camera
    twice = StereoCalibration(2 * cam.width, 2 * cam.height, 2 * cam.fx, 2 * cam.fx, (2 * cam.width - 1) / 2,
                              (2 * cam.height - 1) / 2, cam.baseline)
    assert camera_mismatch(twice, cam) == []
    for field, value, words in (("baseline", cam.baseline * 1.05, "baseline"), ("cx", twice.cx + 12, "principal point"),
                                ("fy", twice.fx * 1.1, "pixels not square")):
        other = StereoCalibration(**{**twice.__dict__, field: value})
        (problem,) = camera_mismatch(other, cam)
        assert problem.startswith(words), problem


def _model_aspect(img: np.ndarray, cam: CameraSpec) -> np.ndarray:
    """The top rows of a Middlebury image with the model's aspect ratio."""
    return img[: round(img.shape[1] * cam.height / cam.width)]


def test_rectified_pair_drives_without_warning_and_a_shifted_one_warns(middlebury, navigator):
    left, right = middlebury.left, middlebury.right
    dy, n = rectification_offset(left, right)
    assert n >= 100 and dy < 0.5
    shifted = np.roll(right, 5, axis=0)
    dy, n = rectification_offset(left, shifted)
    assert n >= 100 and dy == pytest.approx(5.0, abs=1.0)

    cam = navigator.camera
    left, right, shifted = (_model_aspect(x, cam) for x in (left, right, shifted))
    navigator.reset()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no warning at all
        v, w = navigator.step(left, right, goal=(3.0, 1.0))  # 741×415 → resampled to 336×188
    assert np.isfinite([v, w]).all()
    vox = navigator.last_voxels
    assert vox is not None and vox.shape == (64, 64, 64) and vox.dtype == np.float32
    assert 0.0 <= vox.min() and vox.max() <= 1.0
    navigator.reset()
    with pytest.warns(UnrectifiedPairWarning, match=r"median 5\.\d px apart vertically"):
        navigator.step(left, shifted, goal=(3.0, 1.0))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # checked on the first pair after reset only
        navigator.step(left, shifted, goal=(3.0, 1.0))


def test_bad_inputs_are_refused(navigator):
    cam = navigator.camera
    img = np.zeros((cam.height, cam.width, 3), np.uint8)
    navigator.reset()
    with pytest.raises(StereoNavError, match="uint8"):
        navigator.step(img.astype(np.float32), img, goal=(1.0, 0.0))
    with pytest.raises(StereoNavError, match="differ in size"):
        navigator.step(img, img[:-2], goal=(1.0, 0.0))
    with pytest.raises(CalibrationError, match="aspect"):
        navigator.step(img[:100], img[:100], goal=(1.0, 0.0))
    with pytest.raises(StereoNavError, match="goal"):
        navigator.step(img, img, goal=(1.0, 0.0, 2.0))


def test_gt_grid_is_not_deployable():
    from stereonav.pipeline.agents import shipped_checkpoint

    with pytest.raises(StereoNavError, match="ground-truth voxels"):
        stereonav.Navigator.from_checkpoint(shipped_checkpoint("gt-grid"))


# -- a simulated episode, exported and driven again -------------------------------------------

class _Recorder:
    """The agent, with each step's observation, pose and action kept."""

    privileged = False

    def __init__(self, agent):
        self.agent, self.steps = agent, []

    def reset(self, info):
        self.agent.reset(info)

    def act(self, obs, info):
        action = self.agent.act(obs, info)
        self.steps.append((obs[LEFT], obs[RIGHT], np.asarray(info["pose"], np.float64), obs[GOAL], action))
        return action


@pytest.fixture(scope="module")
def exported_episode(tmp_path_factory):
    """A short episode of the shipped SNN in apartment_0, exported as a drive folder: its second
    fixed episode, where the robot drives forward and turns (the first only turns on the spot)."""
    import cv2

    from stereonav.envs import PointNavEnv
    from stereonav.envs.episodes import episodes_for_scene
    from stereonav.evaluation.runner import run_episode
    from stereonav.geometry.frames import odometry_from_poses, world_to_robot
    from stereonav.pipeline.agents import make_agent

    agent = _Recorder(make_agent("snn"))  # the Navigator builds its agent the same way
    env = PointNavEnv(scene="apartment_0", camera=agent.agent.camera, max_steps=8)
    try:
        episode = episodes_for_scene("apartment_0", 2)[1]
        run_episode(env, agent, episode)
        cam = env.camera
    finally:
        env.close()
    root = tmp_path_factory.mktemp("drive")
    pairs = root / "pairs"
    (pairs / "left").mkdir(parents=True)
    (pairs / "right").mkdir()
    poses = np.stack([step[2] for step in agent.steps])
    odo = odometry_from_poses(poses)
    lines = ["frame,x,y,yaw"]
    for i, (left, right, *_) in enumerate(agent.steps):
        cv2.imwrite(str(pairs / "left" / f"{i:06d}.png"), cv2.cvtColor(left, cv2.COLOR_RGB2BGR))
        cv2.imwrite(str(pairs / "right" / f"{i:06d}.png"), cv2.cvtColor(right, cv2.COLOR_RGB2BGR))
        lines.append(f"{i:06d}," + ",".join(repr(float(v)) for v in odo[i]))
    (pairs / "odometry.csv").write_text("\n".join(lines) + "\n")
    calib = StereoCalibration(cam.width, cam.height, cam.fx, cam.fy, cam.cx, cam.cy, cam.baseline)
    _write(root / "camera.yaml", calib.to_yaml())
    goal = world_to_robot(episode.start, [episode.goal[:2]])[0]
    actions = np.stack([step[4] for step in agent.steps])
    # the Navigator's point goal, from the odometry and the goal in the start frame, is the env's
    from stereonav.geometry.frames import goal_in_robot_frame

    for pose, step in zip(odo, agent.steps):
        np.testing.assert_allclose(goal_in_robot_frame(pose, goal), step[3], atol=1e-5)
    return root, pairs, goal, actions


def test_drive_reproduces_a_simulated_episode(exported_episode, capsys):
    from stereonav.cli.main import main

    root, pairs, goal, actions = exported_episode
    assert len(actions) >= 4 and np.ptp(actions, axis=0).max() > 0  # the actions change along the episode
    out = root / "out"
    assert main(["drive", "--pairs", str(pairs), "--calib", str(root / "camera.yaml"),
                 "--goal", repr(float(goal[0])), repr(float(goal[1])), "--out", str(out)]) == 0
    summary = capsys.readouterr().out.strip().splitlines()
    assert len(summary) == 1 and summary[0].startswith(f"stereonav drive: {len(actions)} pairs") and "snn on torch" in summary[0]
    with open(out / "actions.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["frame"] for r in rows] == [f"{i:06d}" for i in range(len(actions))]
    got = np.array([[float(r["v"]), float(r["omega"])] for r in rows])
    np.testing.assert_allclose(got, actions, atol=1e-5)


def test_drive_without_odometry_or_out_prints_the_actions(exported_episode, tmp_path, capsys):
    """``*_left.png`` / ``*_right.png`` side by side, no odometry.csv: standing still, said once."""
    import shutil

    from stereonav.cli.main import main

    root, pairs, goal, _ = exported_episode
    for i in range(2):
        for side in ("left", "right"):
            shutil.copy(pairs / side / f"{i:06d}.png", tmp_path / f"{i:06d}_{side}.png")
    assert main(["drive", "--pairs", str(tmp_path), "--calib", str(root / "camera.yaml"),
                 "--goal", str(goal[0]), str(goal[1])]) == 0
    captured = capsys.readouterr()
    assert captured.out.splitlines()[0] == "frame,v,omega" and len(captured.out.splitlines()) == 3
    assert captured.err.count("standing still") == 1 and "stereonav drive: 2 pairs" in captured.err
    # a pair missing its right image is refused
    (tmp_path / "000001_right.png").unlink()
    assert main(["drive", "--pairs", str(tmp_path), "--calib", str(root / "camera.yaml"), "--goal", "1", "0"]) == 2
    assert "without both images, e.g. 000001" in capsys.readouterr().err


def test_drive_help_lists_its_options(capsys):
    from stereonav.cli.main import main

    with pytest.raises(SystemExit) as exit_:
        main(["drive", "--help"])
    assert exit_.value.code == 0
    text = capsys.readouterr().out
    for option in ("--pairs", "--calib", "--goal X Y", "--checkpoint", "--out", "--runtime {torch,onnx,openvino}"):
        assert option in text


def test_import_stereonav_stays_light():
    import subprocess
    import sys

    code = "import sys, stereonav; print('torch' in sys.modules); print(stereonav.Navigator.__name__)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["False", "Navigator"]
