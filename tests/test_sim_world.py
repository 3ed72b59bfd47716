"""The MuJoCo world: depth, voxels, collisions, occupancy map, determinism, lights.

Uses a tiny hand-built scene with known geometry and small images, so the whole file is quick.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import ndimage

from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec, voxelize_depth
from stereonav.sim.scenes import Item, Material, Room, SceneSpec

WALL_FACE_X = 4.95  # the test wall's face towards the robot
BOX = dict(x=3.0, y=3.5, half=0.25, height=0.5)


def _test_scene() -> SceneSpec:
    """A 6 × 6 m room: a wall (face at x = 4.95) and a 0.5 m box at (3.0, 3.5)."""
    h = BOX["half"]
    return SceneSpec(
        name="test_box_room",
        split="procedural",
        style="apartment",
        seed=0,
        bounds=(0.0, 6.0, 0.0, 6.0),
        rooms=1,
        room_list=(Room("room", (0.0, 6.0, 0.0, 6.0), "floor"),),
        items=(
            Item("wall", "box", (5.0, 3.0, 1.3), (0.05, 3.0, 1.3), 0.0, "wall"),
            Item("box", "box", (BOX["x"], BOX["y"], BOX["height"] / 2), (h, h, BOX["height"] / 2), 0.0, "box"),
        ),
        materials=(
            Material("floor", "wood_planks_1", cube=False, texuniform=True, texrepeat=(0.5, 0.5)),
            Material("wall", "brick_wall_1"),
            Material("box", "cardboard_1"),
            Material("ceiling", None, rgba=(0.9, 0.9, 0.9, 1.0)),
        ),
        lights=((2.0, 3.0, 2.4), (4.0, 3.0, 2.4)),
    )


@pytest.fixture(scope="module")
def world():
    from stereonav.sim.world import World

    w = World(camera=CameraSpec(width=96, height=64))
    w.load(_test_scene())
    yield w
    w.close()


def test_wall_depth_is_metric(world):
    world.set_pose((1.0, 3.0, 0.0))  # looking +x at the wall, box out of the middle rows
    depth = world.render()["depth"]
    assert depth.shape == (64, 96) and depth.dtype == np.float32
    # the wall fills the upper middle of the image: depth along the optical axis is constant
    centre = depth[10:26, 40:56]  # rows above 7 see the ceiling (2.1 m above the camera)
    np.testing.assert_allclose(centre, WALL_FACE_X - 1.0, atol=2e-3)


def test_images_shapes_and_right_camera_offset(world):
    world.set_pose((1.0, 3.0, 0.0))
    out = world.render()
    assert out["left"].shape == out["right"].shape == (64, 96, 3)
    assert out["left"].dtype == np.uint8
    assert not np.array_equal(out["left"], out["right"])
    assert out["left"].std() > 5  # textured, lit, not blank


def test_stereo_disparity_of_near_box(world):
    """The box (front face 1.75 m away) is shifted by f·B/z pixels between left and right."""
    cam = world.camera
    world.set_pose((1.0, 3.0, 0.0))
    out = world.render()
    depth = out["depth"]
    box_px = np.abs(depth - 1.75) < 0.02  # (H, W) pixels on the box's front face
    assert box_px.sum() > 20
    rows, cols = np.nonzero(box_px)
    left, right = out["left"].astype(float), out["right"].astype(float)
    costs = []
    for s in range(0, 12):
        ok = cols - s >= 0
        costs.append(np.abs(left[rows[ok], cols[ok]] - right[rows[ok], cols[ok] - s]).mean())
    expected = cam.disparity_from_depth(1.75)  # 48 · 0.12 / 1.75 ≈ 3.3 px
    assert abs(int(np.argmin(costs)) - expected) <= 1.0


def test_box_lands_in_the_right_voxels(world):
    cam = world.camera
    world.set_pose((1.0, 3.0, 0.0))
    depth = world.render()["depth"]
    grid = GridSpec()
    vox = voxelize_depth(depth, cam, grid)  # (64, 64, 64) [x left, y up, z forward]
    left_cam_y = 3.0 + cam.baseline / 2
    # the box in grid coordinates: x = y_world - y_cam, z = x_world - x_cam, y = height
    x_lo, x_hi = BOX["y"] - BOX["half"] - left_cam_y, BOX["y"] + BOX["half"] - left_cam_y
    z_face = BOX["x"] - BOX["half"] - 1.0
    ix = np.floor((np.array([x_lo, x_hi]) - grid.x_min) / grid.voxel_size).astype(int)
    iz = int(np.floor(z_face / grid.voxel_size))
    near = vox[:, :, : iz + 3]  # everything closer than just behind the box's front face
    occ = np.argwhere(near)
    assert len(occ) > 5
    assert occ[:, 0].min() >= ix[0] - 1 and occ[:, 0].max() <= ix[1] + 1
    assert occ[:, 1].max() <= int(BOX["height"] / grid.voxel_size)
    assert set(occ[:, 2]) <= {iz - 1, iz, iz + 1}
    assert vox[ix[0] + 1 : ix[1], 1:4, iz - 1 : iz + 2].any(axis=2).all()
    # the wall: occupied at its depth straight ahead
    iz_wall = int(np.floor((WALL_FACE_X - 1.0) / grid.voxel_size))
    assert vox[32, 10:20, iz_wall - 1 : iz_wall + 1].any(axis=1).all()


def test_collisions_and_footprint_radius(world):
    r = world.robot.radius
    assert world.collides((5.0, 3.0, 0.0))  # inside the wall
    assert not world.collides((1.0, 1.0, 0.3))
    assert world.collides((WALL_FACE_X - r + 0.01, 1.0, 0.0))
    assert not world.collides((WALL_FACE_X - r - 0.01, 1.0, 0.0))
    # the box: its side at x = 2.75; the footprint touches it from 0.18 m away, whatever the yaw
    for yaw in (0.0, 1.0, 2.5):
        assert world.collides((BOX["x"] - BOX["half"] - r + 0.01, BOX["y"], yaw))
        assert not world.collides((BOX["x"] - BOX["half"] - r - 0.01, BOX["y"], yaw))
    # collides() does not move the robot
    world.set_pose((1.0, 3.0, 0.0))
    before = world.render()["depth"]
    world.collides((2.0, 2.0, 1.0))
    np.testing.assert_array_equal(world.pose, [1.0, 3.0, 0.0])
    np.testing.assert_array_equal(world.render()["depth"], before)


def test_occupancy_map_matches_layout(world):
    om = world.occupancy_map(0.05)
    assert om.grid.shape == (120, 120) and om.origin == (0.0, 0.0)
    assert om.grid[int(3.5 / 0.05), int(3.0 / 0.05)]  # the box
    assert om.grid[int(1.0 / 0.05), int(5.0 / 0.05)]  # the wall
    assert not om.grid[int(3.0 / 0.05), int(1.0 / 0.05)]  # open floor


def test_occupancy_map_agrees_with_collides_on_random_poses():
    """In a real scene: far from every mapped obstacle → no collision; deep inside → collision."""
    from stereonav.sim.world import World

    w = World(camera=CameraSpec(width=64, height=48))
    w.load("apartment_4")
    om = w.occupancy_map(0.05)
    dist = ndimage.distance_transform_edt(~om.grid) * om.resolution  # (rows, cols) m to the nearest obstacle cell
    r, tol = w.robot.radius, 0.08  # tolerance: cell discretisation of both the pose and the obstacle edges
    rng = np.random.default_rng(0)
    x0, x1, y0, y1 = w.scene.bounds
    checked_free = checked_hit = 0
    for _ in range(1500):
        pose = (rng.uniform(x0, x1), rng.uniform(y0, y1), rng.uniform(-math.pi, math.pi))
        row, col = om.world_to_cell(pose[:2])
        d = dist[row, col]
        if d > r + tol:
            assert not w.collides(pose), pose
            checked_free += 1
        elif d < r - tol:
            assert w.collides(pose), pose
            checked_hit += 1
    assert checked_free > 100 and checked_hit > 100


def test_render_is_deterministic_across_loads(world):
    from stereonav.sim.world import World

    w2 = World(camera=CameraSpec(width=96, height=64))  # a second World shares the GL context
    w2.load("apartment_0")
    w2.load(_test_scene())
    w2.set_pose((1.2, 2.5, 0.4))
    world.set_pose((1.2, 2.5, 0.4))
    a, b = world.render(), w2.render()
    np.testing.assert_array_equal(a["left"], b["left"])
    np.testing.assert_array_equal(a["depth"], b["depth"])
    w2.close()


def test_lights_change_the_image_not_the_depth(world):
    world.set_pose((1.0, 3.0, 0.0))
    world.randomize_lights(None)
    base = world.render()
    world.randomize_lights(1)
    one = world.render()
    world.randomize_lights(2)
    two = world.render()
    world.randomize_lights(1)
    again = world.render()
    world.randomize_lights(None)
    restored = world.render()
    assert np.abs(one["left"].astype(int) - two["left"].astype(int)).mean() > 1.0
    np.testing.assert_array_equal(one["depth"], two["depth"])
    np.testing.assert_array_equal(one["left"], again["left"])  # deterministic from the seed
    np.testing.assert_array_equal(base["left"], restored["left"])


def test_bad_inputs(world):
    from stereonav.errors import UnknownSceneError

    with pytest.raises(ValueError, match="pose"):
        world.set_pose((1.0, 2.0))
    with pytest.raises(ValueError, match="finite"):
        world.collides((np.nan, 0.0, 0.0))
    with pytest.raises(UnknownSceneError, match="apartment_0"):
        world.load("nowhere")


def test_cli_scenes_json_and_render(tmp_path, capsys):
    import json

    from stereonav.cli.main import main

    assert main(["scenes", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["scenes"]) == 13 and {"name", "split", "style", "rooms", "width_m"} <= set(out["scenes"][0])
    assert main(["render", "apartment_4", "--out", str(tmp_path), "--resolution", "64", "48", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    for name in ("left", "right", "depth", "voxels", "topdown"):
        assert (tmp_path / f"{name}.png").stat().st_size > 1000
    assert info["occupied_voxels"] > 0
    assert main(["render", "nowhere", "--out", str(tmp_path)]) == 2
    assert "apartment_0" in capsys.readouterr().err
