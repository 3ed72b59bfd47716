"""``stereonav render SCENE --out DIR``: what the robot sees, as PNGs.

Writes ``left.png``, ``right.png`` (the stereo pair), ``depth.png`` (the left camera's metric
depth with a colour bar), ``voxels.png`` (the 64³ ground-truth occupancy from that depth: a 3-D
view and top/side projections) and ``topdown.png`` (the scene's occupancy map with the robot and
its camera frustum).
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", help="scene name (see `stereonav scenes`) or procedural:STYLE:SEED")
    parser.add_argument("--out", required=True, type=Path, help="output directory (created)")
    parser.add_argument("--resolution", nargs=2, type=int, metavar=("W", "H"), default=None, help="image size (default: the camera's, 336 188)")
    parser.add_argument("--pose", nargs=3, type=float, metavar=("X", "Y", "YAW"), default=None,
                        help="robot pose in the world frame (m, m, rad); default: a free spot looking into the largest room")
    parser.add_argument("--light-seed", type=int, default=None, help="randomise the lights with this seed")
    parser.add_argument("--json", action="store_true", help="print one JSON object describing the outputs")


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from stereonav.errors import StereoNavError
    from stereonav.geometry.camera import DEFAULT_RESOLUTION, CameraSpec
    from stereonav.geometry.grid import GridSpec, voxelize_depth
    from stereonav.sim.world import World, default_view_pose

    width, height = args.resolution or DEFAULT_RESOLUTION
    try:
        camera = CameraSpec(width=width, height=height)
    except ValueError as exc:
        raise StereoNavError(str(exc)) from None
    world = World(camera=camera)
    world.load(args.scene)
    scene = world.scene
    assert scene is not None  # just loaded
    pose = np.asarray(args.pose, dtype=float) if args.pose is not None else default_view_pose(world)
    if world.collides(pose):
        raise StereoNavError(f"pose {pose.tolist()} is inside an obstacle of {scene.name}; pick a free spot")
    world.set_pose(pose)
    if args.light_seed is not None:
        world.randomize_lights(args.light_seed)
    obs = world.render()
    grid = GridSpec()
    voxels = voxelize_depth(obs["depth"], camera, grid)
    args.out.mkdir(parents=True, exist_ok=True)
    files = {
        "left": _save_rgb(obs["left"], args.out / "left.png"),
        "right": _save_rgb(obs["right"], args.out / "right.png"),
        "depth": _save_depth(obs["depth"], camera, args.out / "depth.png"),
        "voxels": _save_voxels(voxels, grid, args.out / "voxels.png"),
        "topdown": _save_topdown(world, pose, args.out / "topdown.png"),
    }
    world.close()
    summary = {"scene": scene.name, "pose": [round(float(v), 4) for v in pose], "resolution": [width, height],
               "occupied_voxels": int(voxels.sum()), "files": {k: str(v) for k, v in files.items()}}
    if args.json:
        print(json.dumps(summary))
    else:
        print(f"{scene.name} at pose ({pose[0]:.2f}, {pose[1]:.2f}, {math.degrees(pose[2]):.0f}°): "
              f"{int(voxels.sum())} occupied voxels; wrote {', '.join(p.name for p in files.values())} to {args.out}")
    return 0


def _save_rgb(img, path: Path) -> Path:
    from PIL import Image

    Image.fromarray(img).save(path)
    return path


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save_depth(depth, camera, path: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 6.4 * camera.height / camera.width + 0.6), dpi=110)
    im = ax.imshow(depth, cmap="turbo", vmin=0.0, vmax=min(float(depth.max()), 8.0))
    ax.set_title(f"left-camera depth (m), {camera.width}×{camera.height}")
    ax.axis("off")
    fig.colorbar(im, ax=ax, fraction=0.046, pad=0.02, label="metres along the optical axis")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _save_voxels(voxels, grid, path: Path) -> Path:
    """3-D scatter of occupied voxel centres plus top (x–z) and side (z–y) projections."""
    import numpy as np

    plt = _plt()
    fig = plt.figure(figsize=(13, 4.4), dpi=100)
    occ = np.argwhere(voxels)  # (N, 3) [ix, iy, iz]
    centres = grid.voxel_centre(occ[:, 0], occ[:, 1], occ[:, 2]).T if len(occ) else np.zeros((0, 3))  # (N, 3)
    ax = fig.add_subplot(1, 3, 1, projection="3d")
    if len(centres):
        # plot in a right-handed view: forward (z) into the screen, left (x) to the left, up (y) up
        ax.scatter(centres[:, 2], -centres[:, 0], centres[:, 1], c=centres[:, 1], cmap="viridis", s=2, marker="s")
    ax.set_xlabel("z forward (m)")
    ax.set_ylabel("-x right (m)")
    ax.set_zlabel("y up (m)")
    ax.set_xlim(0, grid.extent)
    ax.set_ylim(-grid.extent / 2, grid.extent / 2)
    ax.set_zlim(0, 3.0)
    ax.view_init(elev=25, azim=-130)
    ax.set_title(f"{grid.n}³ voxels, {len(occ)} occupied")
    top = voxels.max(axis=1)  # (x, z)
    ax2 = fig.add_subplot(1, 3, 2)
    ax2.imshow(top.T, origin="lower", cmap="Greys", extent=(grid.x_min, -grid.x_min, 0, grid.extent))
    ax2.invert_xaxis()  # x is to the left: show left on the left
    ax2.set_xlabel("x left (m)")
    ax2.set_ylabel("z forward (m)")
    ax2.set_title("top view (max over height)")
    side = voxels.max(axis=0)  # (y, z)
    ax3 = fig.add_subplot(1, 3, 3)
    ax3.imshow(side, origin="lower", cmap="Greys", extent=(0, grid.extent, 0, grid.extent), aspect="auto")
    ax3.set_ylim(0, 3.0)
    ax3.set_xlabel("z forward (m)")
    ax3.set_ylabel("y up (m)")
    ax3.set_title("side view (max over x)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def _save_topdown(world, pose, path: Path) -> Path:
    import numpy as np

    from stereonav.sim.raster import inflate

    plt = _plt()
    om = world.occupancy_map()
    inflated = inflate(om.grid, world.robot.radius, om.resolution)
    img = np.where(om.grid, 0.0, np.where(inflated, 0.75, 1.0))
    fig, ax = plt.subplots(figsize=(7, 7), dpi=100)
    ax.imshow(img, origin="lower", cmap="gray", vmin=0, vmax=1, extent=om.extent)
    for d in world.scene.doors:
        ax.plot(*d.xy, marker="s", color="tab:green", ms=4)
    x, y, yaw = pose
    ax.add_patch(plt.Circle((x, y), world.robot.radius, color="tab:red", alpha=0.8))
    half_fov = math.radians(world.camera.hfov_deg) / 2
    reach = 3.0
    for a in (yaw - half_fov, yaw + half_fov):
        ax.plot([x, x + reach * math.cos(a)], [y, y + reach * math.sin(a)], color="tab:orange", lw=1.5)
    ax.arrow(x, y, 0.5 * math.cos(yaw), 0.5 * math.sin(yaw), width=0.03, color="tab:red")
    ax.set_xlim(om.extent[0], om.extent[1])
    ax.set_ylim(om.extent[2], om.extent[3])
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(f"{world.scene.name}: obstacles (black), robot-radius margin (grey), doors (green)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
