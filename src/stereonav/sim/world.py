"""The simulator: one robot with a stereo rig in one scene at a time.

Rendering uses MuJoCo's low-level path (``MjrContext`` + ``mjr_render`` + ``mjr_readPixels``) with
MSAA off: the left and right cameras are drawn side by side into one offscreen buffer and read
back in a single ``mjr_readPixels`` (colour + depth), which is what makes 336×188 stereo cheap on
llvmpipe. Metric depth comes from the z-buffer: ``near / (1 − z · (1 − near / far))``.

The robot is moved kinematically (three joints x, y, yaw; ``mj_kinematics`` + ``mj_camlight``).
``collides`` asks MuJoCo whether the robot's cylinder, placed at a pose, touches any scene
collider; ``occupancy_map`` rasterises the same colliders top-down, so the two agree.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from stereonav.errors import StereoNavError
from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.robot import RobotSpec, robot_top
from stereonav.navigation.occupancy import OccupancyMap
from stereonav.sim import gl
from stereonav.sim.builder import (
    FLOOR_CLEARANCE,
    RENDER_GROUPS,
    BuiltScene,
    compile_scene,
)
from stereonav.sim.raster import Footprint, rasterize
from stereonav.sim.scenes import SceneSpec, get_scene


class _RenderContext:
    """An ``MjrContext`` bound to one compiled model (textures uploaded); freed on scene change."""

    def __init__(self, model: mujoco.MjModel):
        self.ctx = mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_50)
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, self.ctx)
        gl.register_render_context(self)

    def free(self) -> None:
        if self.ctx is not None:
            self.ctx.free()
            self.ctx = None


class World:
    """A MuJoCo scene with the stereo robot. Not thread-safe; one GL context per process."""

    def __init__(self, camera: CameraSpec = CameraSpec(), robot: RobotSpec = RobotSpec()):
        self.camera = camera
        self.robot = robot
        self._scene: SceneSpec | None = None
        self._built: BuiltScene | None = None
        self._data: mujoco.MjData | None = None
        self._render_ctx: _RenderContext | None = None
        self._pose = np.zeros(3)
        self._synced_pose: np.ndarray | None = None
        self._maps: dict[float, OccupancyMap] = {}
        self._light_base: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        w, h = camera.width, camera.height
        self._rgb = np.zeros((h, 2 * w, 3), dtype=np.uint8)  # (H, 2W, 3) both cameras, bottom-up
        self._zbuf = np.zeros((h, 2 * w), dtype=np.float32)  # (H, 2W) z-buffer in [0, 1]
        self._zbuf_left = np.zeros((h, w), dtype=np.float32)  # render_depth's: the left camera only
        self._opt = mujoco.MjvOption()
        self._opt.geomgroup[:] = 0
        for g in RENDER_GROUPS:
            self._opt.geomgroup[g] = 1
        self._cam = mujoco.MjvCamera()
        self._cam.type = mujoco.mjtCamera.mjCAMERA_FIXED
        self._pert = mujoco.MjvPerturb()
        self._scn: mujoco.MjvScene | None = None

    # -- scene ------------------------------------------------------------------------------------
    def load(self, scene: str | SceneSpec) -> None:
        """Build and compile ``scene`` (a name, ``procedural:STYLE:SEED`` or a SceneSpec).

        A no-op when that scene is already loaded. The GL context is reused; only the model's
        render context (textures) is rebuilt.
        """
        spec = get_scene(scene) if isinstance(scene, str) else scene
        if not isinstance(spec, SceneSpec):
            raise StereoNavError(f"World.load expects a scene name or SceneSpec, got {type(scene).__name__}")
        if self._scene is not None and spec == self._scene:
            return
        built = compile_scene(spec, self.camera, self.robot)
        if self._render_ctx is not None:
            self._render_ctx.free()
            self._render_ctx = None
        self._scene, self._built = spec, built
        self._data = mujoco.MjData(built.model)
        self._scn = None
        self._maps = {}
        m = built.model
        self._light_base = (m.light_diffuse.copy(), m.light_ambient.copy(), m.light_specular.copy(), m.vis.headlight.diffuse.copy())
        self._synced_pose = None
        self.set_pose(self._pose)

    @property
    def scene(self) -> SceneSpec | None:
        """The loaded scene, None before the first ``load``."""
        return self._scene

    def _loaded(self) -> SceneSpec:
        if self._scene is None:
            raise StereoNavError("no scene loaded: call World.load(name) first")
        return self._scene

    def _compiled(self) -> BuiltScene:
        self._loaded()
        assert self._built is not None  # load() sets it together with the scene
        return self._built

    @property
    def model(self) -> mujoco.MjModel:
        return self._compiled().model

    @property
    def data(self) -> mujoco.MjData:
        self._loaded()
        assert self._data is not None  # load() sets it together with the scene
        return self._data

    # -- pose and collisions --------------------------------------------------------------------------
    @property
    def pose(self) -> np.ndarray:
        """Current robot pose ``(x, y, yaw)`` (a copy)."""
        return self._pose.copy()

    def set_pose(self, pose) -> None:
        """Place the robot (and both cameras) at ``(x, y, yaw)``; no collision check."""
        self._pose = _as_pose(pose)
        self._sync(self._pose)

    def _sync(self, pose: np.ndarray) -> None:
        if self._synced_pose is not None and np.array_equal(pose, self._synced_pose):
            return
        m, d = self.model, self.data
        d.qpos[self._compiled().robot_qpos] = pose
        mujoco.mj_kinematics(m, d)
        mujoco.mj_camlight(m, d)
        self._synced_pose = pose.copy()

    def collides(self, pose) -> bool:
        """Would the robot's cylinder at ``pose`` touch a wall or furniture? (MuJoCo ``mj_collision``.)

        Does not move the robot: the current pose is restored lazily before the next render.
        """
        p = _as_pose(pose)
        m, d = self.model, self.data
        if self._synced_pose is None or not np.array_equal(p, self._synced_pose):
            d.qpos[self._compiled().robot_qpos] = p
            mujoco.mj_kinematics(m, d)
            self._synced_pose = None  # cameras not updated: resync before rendering
        mujoco.mj_collision(m, d)
        return bool(d.ncon > 0)

    # -- maps -------------------------------------------------------------------------------------------
    def colliders(self) -> list[Footprint]:
        """Top-down prisms of every scene geom the robot can collide with (from the compiled model)."""
        m = self.model
        d = mujoco.MjData(m)
        mujoco.mj_kinematics(m, d)
        robot_body = m.body("robot").id
        out = []
        for g in range(m.ngeom):
            if m.geom_bodyid[g] == robot_body or (m.geom_contype[g] == 0 and m.geom_conaffinity[g] == 0):
                continue
            t = m.geom_type[g]
            x, y, z = d.geom_xpos[g]
            rot = d.geom_xmat[g].reshape(3, 3)
            size = m.geom_size[g]
            if t == mujoco.mjtGeom.mjGEOM_BOX:
                yaw = math.atan2(rot[1, 0], rot[0, 0])
                half_z = float(np.abs(rot[2]) @ size)
                out.append(Footprint("box", x, y, size[0], size[1], yaw, z - half_z, z + half_z))
            elif t == mujoco.mjtGeom.mjGEOM_CYLINDER:
                out.append(Footprint("cylinder", x, y, size[0], size[0], 0.0, z - size[1], z + size[1]))
            elif t == mujoco.mjtGeom.mjGEOM_SPHERE:
                out.append(Footprint("cylinder", x, y, size[0], size[0], 0.0, z - size[0], z + size[0]))
            elif t == mujoco.mjtGeom.mjGEOM_CAPSULE:
                out.append(Footprint("cylinder", x, y, size[0], size[0], 0.0, z - size[1] - size[0], z + size[1] + size[0]))
            else:  # mesh, ellipsoid, ...: its oriented bounding box
                centre, half = m.geom_aabb[g][:3], m.geom_aabb[g][3:]
                cx, cy, cz = d.geom_xpos[g] + rot @ centre
                corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * half
                w = corners @ rot.T  # (8, 3)
                hx, hy, hz = np.abs(w).max(axis=0)
                out.append(Footprint("box", cx, cy, hx, hy, 0.0, cz - hz, cz + hz))
        return out

    def occupancy_map(self, resolution: float = 0.05) -> OccupancyMap:
        """Top-down obstacle map of the scene (NOT inflated), cached per scene and resolution.

        A cell is an obstacle where a collider overlaps it anywhere between ``FLOOR_CLEARANCE``
        and the top of the robot (the camera mast): the same geoms and heights ``collides`` tests.
        """
        if resolution <= 0:
            raise ValueError(f"map resolution must be positive, got {resolution}")
        if resolution not in self._maps:
            band = (FLOOR_CLEARANCE, robot_top(self.camera, self.robot))
            grid, origin = rasterize(self.colliders(), self._loaded().bounds, resolution, band)
            self._maps[resolution] = OccupancyMap(grid, origin, resolution)
        om = self._maps[resolution]
        return OccupancyMap(om.grid.copy(), om.origin, om.resolution)

    # -- rendering --------------------------------------------------------------------------------------
    def _ensure_render(self) -> tuple[mujoco.MjvScene, mujoco.MjrContext]:
        """The scene and render context of the loaded model, created on first use."""
        if self._render_ctx is None:
            gl.gl_context()
            self._render_ctx = _RenderContext(self.model)
            self._scn = mujoco.MjvScene(self.model, maxgeom=max(1000, 2 * self.model.ngeom))
        assert self._scn is not None  # created together with the render context
        return self._scn, self._render_ctx.ctx

    def render(self, depth: bool = True) -> dict:
        """Stereo RGB and the left camera's metric depth at the current pose.

        Returns ``{"left": (H, W, 3) uint8, "right": (H, W, 3) uint8, "depth": (H, W) float32}``
        (``depth`` only when asked), depth in metres along the left camera's optical axis.
        """
        scn, ctx = self._ensure_render()
        self._sync(self._pose)
        m, d = self.model, self.data
        w, h = self.camera.width, self.camera.height
        left_id, right_id = self._compiled().camera_ids
        # several Worlds share the process's GL context: bind this one's offscreen buffer
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, ctx)
        self._cam.fixedcamid = left_id
        mujoco.mjv_updateScene(m, d, self._opt, self._pert, self._cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
        mujoco.mjr_render(mujoco.MjrRect(0, 0, w, h), scn, ctx)
        self._cam.fixedcamid = right_id
        mujoco.mjv_updateCamera(m, d, self._cam, scn)  # same geoms and lights, other viewpoint
        mujoco.mjr_render(mujoco.MjrRect(w, 0, w, h), scn, ctx)
        mujoco.mjr_readPixels(self._rgb, self._zbuf if depth else None, mujoco.MjrRect(0, 0, 2 * w, h), ctx)
        rgb = self._rgb[::-1]  # readPixels is bottom-up
        out = {"left": np.ascontiguousarray(rgb[:, :w]), "right": np.ascontiguousarray(rgb[:, w:])}
        if depth:
            near, far = self.camera.znear, self.camera.zfar  # extent is 1 (builder)
            z = self._zbuf[::-1, :w].astype(np.float64)
            out["depth"] = (near / (1.0 - z * (1.0 - near / far))).astype(np.float32)
        return out

    def render_depth(self) -> np.ndarray:
        """The left camera's metric depth alone, (H, W) float32 metres: equal to ``render()["depth"]``.

        For image-free collection (voxels need depth, not RGB): one camera instead of two, drawn
        in segmentation mode (flat colours: no lighting, textures, shadows or reflections), which
        leaves the z-buffer unchanged and costs several times less on a software renderer.
        """
        scn, ctx = self._ensure_render()
        self._sync(self._pose)
        m, d = self.model, self.data
        w, h = self.camera.width, self.camera.height
        mujoco.mjr_setBuffer(mujoco.mjtFramebuffer.mjFB_OFFSCREEN, ctx)
        self._cam.fixedcamid = self._compiled().camera_ids[0]
        mujoco.mjv_updateScene(m, d, self._opt, self._pert, self._cam, mujoco.mjtCatBit.mjCAT_ALL, scn)
        flags = (mujoco.mjtRndFlag.mjRND_SEGMENT, mujoco.mjtRndFlag.mjRND_SHADOW,
                 mujoco.mjtRndFlag.mjRND_REFLECTION, mujoco.mjtRndFlag.mjRND_SKYBOX)
        saved = [int(scn.flags[f]) for f in flags]
        scn.flags[flags[0]] = 1
        for f in flags[1:]:
            scn.flags[f] = 0
        try:
            mujoco.mjr_render(mujoco.MjrRect(0, 0, w, h), scn, ctx)
        finally:  # the scene is shared with render(): give it its shading back
            for f, value in zip(flags, saved):
                scn.flags[f] = value
        mujoco.mjr_readPixels(None, self._zbuf_left, mujoco.MjrRect(0, 0, w, h), ctx)
        near, far = self.camera.znear, self.camera.zfar
        z = self._zbuf_left[::-1].astype(np.float64)
        return (near / (1.0 - z * (1.0 - near / far))).astype(np.float32)

    def randomize_lights(self, seed: int | None) -> None:
        """Randomise light colour and intensity (domain randomisation), deterministic from ``seed``.

        One overall intensity factor in [0.6, 1.4], one colour tint (a warm–cool shift plus a small
        random hue) shared by all lights, and a ±15 % per-light jitter. ``None`` restores the scene's
        own lights. Changes model fields only: no recompile, depth is unaffected.
        """
        m = self.model
        assert self._light_base is not None  # load() records it with the scene
        base_diffuse, base_ambient, base_specular, base_head = self._light_base
        if seed is None:
            m.light_diffuse[:], m.light_ambient[:], m.light_specular[:] = base_diffuse, base_ambient, base_specular
            m.vis.headlight.diffuse[:] = base_head
            return
        rng = np.random.default_rng([int(seed), 0x11647])
        intensity = rng.uniform(0.6, 1.4)
        warm = rng.uniform(-1.0, 1.0)  # + warm (more red), - cool (more blue)
        tint = np.array([1.0 + 0.18 * warm, 1.0, 1.0 - 0.18 * warm]) * rng.uniform(0.9, 1.1, size=3)
        tint /= tint.max()
        jitter = rng.uniform(0.85, 1.15, size=(m.nlight, 1))
        scale = intensity * tint[None, :] * jitter  # (L, 3)
        m.light_diffuse[:] = np.clip(base_diffuse * scale, 0.0, 1.0)
        m.light_ambient[:] = np.clip(base_ambient * scale, 0.0, 1.0)
        m.light_specular[:] = np.clip(base_specular * intensity, 0.0, 1.0)
        m.vis.headlight.diffuse[:] = np.clip(base_head * intensity * tint, 0.0, 1.0)

    def close(self) -> None:
        """Free the render context of the current scene (the process's GL context stays)."""
        if self._render_ctx is not None:
            self._render_ctx.free()
            self._render_ctx = None
        self._scn = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _as_pose(pose) -> np.ndarray:
    p = np.asarray(pose, dtype=np.float64).reshape(-1)
    if p.shape != (3,):
        raise ValueError(f"pose must be (x, y, yaw), got shape {np.shape(pose)}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"pose must be finite, got {p.tolist()}")
    return p


def default_view_pose(world: World, fov_rays: int = 9) -> np.ndarray:
    """A free pose in the largest room looking into it: among free spots with some clearance,
    the (position, heading) whose camera rays (across the horizontal field of view) run longest
    before they hit an obstacle on the occupancy map. Deterministic; used by ``stereonav render``."""
    from scipy import ndimage  # noqa: PLC0415

    om = world.occupancy_map()
    clearance = ndimage.distance_transform_edt(~om.grid) * om.resolution  # (rows, cols) metres
    scene = world._loaded()
    room = max(scene.room_list, key=lambda r: r.area) if scene.room_list else None
    rows, cols = np.indices(om.grid.shape)
    xy = om.cell_to_world(np.stack([rows, cols], axis=-1))  # (rows, cols, 2)
    ok = clearance > world.robot.radius + 0.2
    if room is not None:
        x0, x1, y0, y1 = room.rect
        inside = (xy[..., 0] > x0) & (xy[..., 0] < x1) & (xy[..., 1] > y0) & (xy[..., 1] < y1)
        ok = ok & inside if (ok & inside).any() else ok
    candidates = xy[ok][:: max(1, int(ok.sum()) // 150)]  # (N, 2), ~150 spots
    half_fov = math.radians(world.camera.hfov_deg) / 2
    steps = np.arange(0.05, 8.0, 0.05)  # (S,)
    best, best_score = np.array([*candidates[0], 0.0]), -1.0
    for x, y in candidates:
        for yaw in np.linspace(-math.pi, math.pi, 16, endpoint=False):
            angles = yaw + np.linspace(-half_fov * 0.8, half_fov * 0.8, fov_rays)  # (R,)
            pts = np.stack([x + np.outer(np.cos(angles), steps), y + np.outer(np.sin(angles), steps)], axis=-1)  # (R, S, 2)
            free = om.is_free(pts)  # (R, S)
            lengths = np.where(free.all(axis=1), steps[-1], np.argmin(free, axis=1) * 0.05)  # (R,)
            score = float(np.minimum(lengths, 5.0).mean())
            if score > best_score:
                best, best_score = np.array([x, y, float(yaw)]), score
    return best
