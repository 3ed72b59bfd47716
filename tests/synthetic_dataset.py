"""Synthetic episodes in the real format: for tests and for measuring the format without a renderer.

The frames are a textured "room" seen from a moving pose: images with structure (gradients,
stripes, noise) so that compression numbers are not flattered by constant images, a planar
depth image (floor and a wall), and voxels computed from that depth exactly as the collector does.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from stereonav.datasets import schema as S
from stereonav.datasets.writer import EpisodeWriter, make_meta, write_meta, write_split
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.grid import GridSpec, voxelize_depth
from stereonav.geometry.robot import RobotSpec


def synthetic_frame(camera: CameraSpec, t: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
    h, w = camera.height, camera.width
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    shift = 3 * t
    base = np.stack(
        [
            (u + shift) * 255.0 / w,
            128 + 100 * np.sin((u + shift) / 7.0) * np.cos(v / 11.0),
            v * 255.0 / h,
        ],
        axis=-1,
    )
    noise = rng.normal(0.0, 2.0, size=(h, w, 3))
    left = np.clip(base + noise, 0, 255).astype(np.uint8)
    right = np.roll(left, -4, axis=1)
    # A wall at distance 1.5 + t/50 m in front, floor below the horizon.
    wall = 1.5 + 0.02 * t
    depth = np.full((h, w), wall, dtype=np.float32)
    below = v > camera.cy + 1
    floor = camera.mount_height * camera.fy / np.maximum(v - camera.cy, 1e-6)
    depth[below] = np.minimum(floor[below], wall)
    return {"left": left, "right": right, "depth": depth}


def write_synthetic_episode(
    root: Path,
    scene: str,
    index: int,
    frames: int,
    camera: CameraSpec,
    grid: GridSpec,
    seed: int = 0,
) -> Path:
    rng = np.random.default_rng([seed, index, frames])
    with EpisodeWriter(root, scene, index, camera, grid) as writer:
        pose = np.array([0.0, 0.0, 0.0])
        for t in range(frames):
            fr = synthetic_frame(camera, t, rng)
            action = np.array([rng.uniform(0.0, 0.5), rng.uniform(-1.0, 1.0)], np.float32)
            d = max(0.0, 3.0 - 0.1 * t)
            theta = 0.1 * t
            writer.add_frame(
                left=fr["left"],
                right=fr["right"],
                depth=fr["depth"],
                voxels=voxelize_depth(fr["depth"], camera, grid),
                goal=np.array([d, np.cos(theta), np.sin(theta)], np.float32),
                action=action,
                pose=pose.copy(),
            )
            pose = pose + [0.05, 0.0, 0.01]
        return writer.commit(
            start=(0.0, 0.0, 0.0), goal_xy=(3.0, 0.0), geodesic_distance=3.0, light_seed=index, success=True, path_length=1.0
        )


def write_synthetic_dataset(
    root: Path,
    scenes=("synth_a", "synth_b"),
    episodes_per_scene: int = 3,
    frames: int = 4,
    camera: CameraSpec | None = None,
    grid: GridSpec | None = None,
) -> Path:
    """A complete small dataset (meta, episodes, split) in ``root``."""
    from stereonav.datasets.reader import scan_episodes

    root = Path(root)
    camera = camera or CameraSpec(64, 48)
    grid = grid or GridSpec()
    meta = make_meta(camera, grid, RobotSpec(), list(scenes), {"synthetic": True})
    meta[S.REQUESTED_FIELD] = {scene: [[0, episodes_per_scene]] for scene in scenes}  # as collect records it
    write_meta(root, meta)
    for scene in scenes:
        for i in range(episodes_per_scene):
            write_synthetic_episode(root, scene, i, frames + i % 2, camera, grid)
    split: dict[str, list[str]] = {"train": [], "val": []}
    for e in scan_episodes(root):
        split[e.split].append(e.key)
    write_split(root, split)
    return root
