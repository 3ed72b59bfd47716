"""SceneSpec → ``mujoco.MjSpec`` → compiled model, with the robot and its stereo rig.

Geom groups (what the cameras render is chosen per group):

==========  ===========================================  =========  ========
group       what                                         rendered   collides
==========  ===========================================  =========  ========
0           walls, solid furniture                       yes        yes
1           visual-only detail (table tops, meshes, ...)  yes        no
2           floor and ceiling                            yes        no
3           invisible collision proxies (mesh footprint)  no         yes
4           the robot's own body                         no         (robot)
==========  ===========================================  =========  ========

Collision filtering: scene colliders have ``contype=1, conaffinity=0`` and the robot
``contype=0, conaffinity=1``, so the only contacts MuJoCo ever reports are robot–scene ones.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from stereonav.geometry.camera import CameraSpec
from stereonav.geometry.robot import RobotSpec, robot_top
from stereonav.sim import assets
from stereonav.sim.scenes import SceneSpec

GROUP_SOLID, GROUP_DETAIL, GROUP_SHELL, GROUP_PROXY, GROUP_ROBOT = 0, 1, 2, 3, 4
RENDER_GROUPS = (GROUP_SOLID, GROUP_DETAIL, GROUP_SHELL)
FLOOR_CLEARANCE = 0.05
"""The robot's collision cylinder starts this high above the floor (never touches it)."""
LEFT_CAMERA, RIGHT_CAMERA = "left", "right"

_Y_UP_TO_Z_UP = np.array([math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0])  # +90° about x


def yaw_quat(yaw: float) -> np.ndarray:
    return np.array([math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, a, b)
    return out


@dataclass
class BuiltScene:
    model: mujoco.MjModel
    robot_qpos: np.ndarray
    """qpos addresses of the robot's x, y, yaw joints."""
    robot_geom: int
    camera_ids: tuple[int, int]
    light_ids: np.ndarray


def build_spec(scene: SceneSpec, camera: CameraSpec = CameraSpec(), robot: RobotSpec = RobotSpec()) -> mujoco.MjSpec:
    """The scene, robot and cameras as an ``MjSpec`` (not compiled)."""
    spec = mujoco.MjSpec()
    spec.modelname = scene.name.replace(":", "_")
    spec.option.gravity = [0.0, 0.0, 0.0]
    _set_visual(spec, camera)
    _add_materials(spec, scene)
    known = {m.name for m in scene.materials}

    def check(material: str, what: str) -> str:
        if material and material not in known:
            raise ValueError(f"scene {scene.name!r}: {what} uses material {material!r}, which is not in scene.materials ({sorted(known)})")
        return material

    _add_shell(spec, scene, check, known)
    _add_items(spec, scene, check)
    _add_lights(spec, scene)
    _add_robot(spec, camera, robot)
    return spec


def _set_visual(spec: mujoco.MjSpec, camera: CameraSpec) -> None:
    spec.stat.extent = 1.0  # so that znear/zfar below are metres
    spec.stat.center = [0.0, 0.0, 1.0]
    spec.visual.map.znear = camera.znear
    spec.visual.map.zfar = camera.zfar
    spec.visual.quality.offsamples = 0  # MSAA off: ~2× faster on llvmpipe
    spec.visual.global_.offwidth = 2 * camera.width  # both cameras side by side in one buffer
    spec.visual.global_.offheight = camera.height
    spec.visual.headlight.ambient = [0.4, 0.4, 0.4]
    spec.visual.headlight.diffuse = [0.3, 0.3, 0.3]
    spec.visual.headlight.specular = [0.05, 0.05, 0.05]


def _add_shell(spec: mujoco.MjSpec, scene: SceneSpec, check, known: set[str]) -> None:
    """Floors (one plane per room) and the ceiling: drawn, never collided with."""
    world = spec.worldbody
    x0, x1, y0, y1 = scene.bounds

    def shell(**kw):
        g = world.add_geom(**kw)
        g.group, g.contype, g.conaffinity = GROUP_SHELL, 0, 0
        return g

    for room in scene.room_list:
        rx0, rx1, ry0, ry1 = room.rect
        shell(type=mujoco.mjtGeom.mjGEOM_PLANE, pos=[(rx0 + rx1) / 2, (ry0 + ry1) / 2, 0.0],
              size=[(rx1 - rx0) / 2, (ry1 - ry0) / 2, 0.05], material=check(room.floor_material, f"room {room.label}"), name=f"floor_{room.label}_{rx0:.2f}_{ry0:.2f}")
    if not scene.room_list:
        shell(type=mujoco.mjtGeom.mjGEOM_PLANE, pos=[(x0 + x1) / 2, (y0 + y1) / 2, 0.0], size=[(x1 - x0) / 2, (y1 - y0) / 2, 0.05], rgba=[0.6, 0.6, 0.6, 1])
    ceiling = shell(type=mujoco.mjtGeom.mjGEOM_BOX, pos=[(x0 + x1) / 2, (y0 + y1) / 2, scene.ceiling_height + 0.05],
                    size=[(x1 - x0) / 2, (y1 - y0) / 2, 0.05], name="ceiling")
    if scene.ceiling_material in known:
        ceiling.material = scene.ceiling_material
    else:  # hand-made scenes may leave the ceiling plain
        ceiling.rgba = [0.92, 0.92, 0.9, 1.0]


def _add_items(spec: mujoco.MjSpec, scene: SceneSpec, check) -> None:
    """Walls and furniture: boxes, cylinders and meshes, solid or collision proxies or detail."""
    world = spec.worldbody
    meshes_added: set[str] = set()
    for i, it in enumerate(scene.items):
        g = world.add_geom(name=f"{it.label}_{i}")
        if it.collide:
            g.contype, g.conaffinity = 1, 0
            g.group = GROUP_SOLID if it.visible else GROUP_PROXY
        else:
            g.contype, g.conaffinity = 0, 0
            g.group = GROUP_DETAIL
        if not it.visible:
            g.rgba = [1.0, 0.0, 1.0, 0.3]
        elif it.material:
            g.material = check(it.material, f"item {i} ({it.label})")
        if it.kind == "box":
            g.type = mujoco.mjtGeom.mjGEOM_BOX
            g.size = list(it.size)
            g.pos = list(it.pos)
            g.quat = yaw_quat(it.yaw)
        elif it.kind == "cylinder":
            g.type = mujoco.mjtGeom.mjGEOM_CYLINDER
            g.size = [it.size[0], it.size[2], 0.0]
            g.pos = list(it.pos)
            g.quat = yaw_quat(it.yaw)
        elif it.kind == "mesh":
            mesh_name = f"mesh_{it.mesh}"
            if it.mesh not in meshes_added:
                s = assets.mesh_scale(it.mesh)
                spec.add_mesh(name=mesh_name, file=str(assets.mesh_path(it.mesh)), scale=[s, s, s])
                meshes_added.add(it.mesh)
            g.type = mujoco.mjtGeom.mjGEOM_MESH
            g.meshname = mesh_name
            g.pos = list(it.pos)  # corrected after compiling, see ``_rest_meshes``
            g.quat = quat_mul(yaw_quat(it.yaw), _Y_UP_TO_Z_UP)
        else:
            raise ValueError(f"scene item {it.label!r} has unknown kind {it.kind!r} (expected box, cylinder or mesh)")


def _add_lights(spec: mujoco.MjSpec, scene: SceneSpec) -> None:
    for k, (lx, ly, lz) in enumerate(scene.lights):
        light = spec.worldbody.add_light(name=f"light_{k}", pos=[lx, ly, lz], dir=[0.0, 0.0, -1.0])
        light.type = mujoco.mjtLightType.mjLIGHT_POINT
        light.castshadow = False
        light.diffuse = [0.75, 0.74, 0.7]
        light.ambient = [0.08, 0.08, 0.08]
        light.specular = [0.15, 0.15, 0.15]
        light.attenuation = [0.7, 0.1, 0.03]


BUILTIN_TEXTURE_SIZE = 128
"""Pixels a side of a procedural texture (one cube face): the speckle's grain."""
_BUILTINS = {"checker": mujoco.mjtBuiltin.mjBUILTIN_CHECKER, "gradient": mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
             "flat": mujoco.mjtBuiltin.mjBUILTIN_FLAT}
_MARKS = {"none": mujoco.mjtMark.mjMARK_NONE, "edge": mujoco.mjtMark.mjMARK_EDGE, "cross": mujoco.mjtMark.mjMARK_CROSS,
          "random": mujoco.mjtMark.mjMARK_RANDOM}


def _add_materials(spec: mujoco.MjSpec, scene: SceneSpec) -> None:
    textures: dict[tuple[str, bool], str] = {}
    for mat in scene.materials:
        m = spec.add_material(name=mat.name)
        m.rgba = list(mat.rgba)
        m.specular = mat.specular
        m.shininess = mat.shininess
        m.emission = mat.emission
        m.texrepeat = list(mat.texrepeat)
        m.texuniform = mat.texuniform
        if not mat.texture:
            continue
        key = (mat.texture, mat.cube)
        if key not in textures:
            kind = mujoco.mjtTexture.mjTEXTURE_CUBE if mat.cube else mujoco.mjtTexture.mjTEXTURE_2D
            name = f"tex{len(textures)}"
            if mat.texture.startswith(assets.BUILTIN_PREFIX):
                tex = assets.parse_builtin_texture(mat.texture)
                spec.add_texture(name=name, type=kind, builtin=_BUILTINS[tex.kind], rgb1=list(tex.rgb1), rgb2=list(tex.rgb2),
                                 mark=_MARKS[tex.mark], markrgb=[1.0 - c for c in tex.rgb1], random=tex.random,
                                 width=BUILTIN_TEXTURE_SIZE, height=BUILTIN_TEXTURE_SIZE)
            else:
                if mat.texture.startswith("mesh:"):
                    path = assets.miniworld_dir() / "meshes" / f"{mat.texture[5:]}.png"
                else:
                    path = assets.texture_path(mat.texture)
                name = f"{name}_{mat.texture.replace('/', '_').replace(':', '_')}"
                spec.add_texture(name=name, type=kind, file=str(path))
            textures[key] = name
        m.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = textures[key]


def _add_robot(spec: mujoco.MjSpec, camera: CameraSpec, robot: RobotSpec) -> None:
    body = spec.worldbody.add_body(name="robot", pos=[0.0, 0.0, 0.0])
    body.add_joint(name="robot_x", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1.0, 0.0, 0.0])
    body.add_joint(name="robot_y", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0.0, 1.0, 0.0])
    body.add_joint(name="robot_yaw", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0])
    top = robot_top(camera, robot)
    g = body.add_geom(name="robot_base", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                      size=[robot.radius, (top - FLOOR_CLEARANCE) / 2.0, 0.0], pos=[0.0, 0.0, (top + FLOOR_CLEARANCE) / 2.0])
    g.group, g.contype, g.conaffinity = GROUP_ROBOT, 0, 1
    g.rgba = [0.9, 0.5, 0.1, 1.0]
    # camera axes in the body frame: x_cam = right = -y_body, y_cam = up = +z, looking along -z_cam = +x_body
    rot = np.array([[0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, rot.flatten())
    for name, side in ((LEFT_CAMERA, 1.0), (RIGHT_CAMERA, -1.0)):
        body.add_camera(name=name, pos=[0.0, side * camera.baseline / 2.0, camera.mount_height], quat=quat, fovy=camera.vfov_deg)


def compile_scene(scene: SceneSpec, camera: CameraSpec = CameraSpec(), robot: RobotSpec = RobotSpec()) -> BuiltScene:
    """Build and compile; meshes are then moved so their bounding boxes rest on the floor."""
    spec = build_spec(scene, camera, robot)
    model = spec.compile()
    _rest_meshes(model, scene)
    jx, jy, jyaw = (model.joint(n).qposadr[0] for n in ("robot_x", "robot_y", "robot_yaw"))
    return BuiltScene(
        model=model,
        robot_qpos=np.array([jx, jy, jyaw]),
        robot_geom=model.geom("robot_base").id,
        camera_ids=(model.camera(LEFT_CAMERA).id, model.camera(RIGHT_CAMERA).id),
        light_ids=np.arange(model.nlight),
    )


def _rest_meshes(model: mujoco.MjModel, scene: SceneSpec) -> None:
    """MuJoCo re-centres a mesh on its own centre when compiling: shift each mesh geom so that its
    world-space bounding box is centred on the item's (x, y) with its bottom at the item's z."""
    for i, it in enumerate(scene.items):
        if it.kind != "mesh":
            continue
        gid = model.geom(f"{it.label}_{i}").id
        mid = model.geom_dataid[gid]
        adr, num = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
        verts = model.mesh_vert[adr : adr + num].astype(np.float64)  # (N, 3) in the geom frame
        rot = np.zeros(9)
        mujoco.mju_quat2Mat(rot, model.geom_quat[gid])
        world = verts @ rot.reshape(3, 3).T + model.geom_pos[gid]  # (N, 3)
        lo, hi = world.min(axis=0), world.max(axis=0)
        target = np.array([it.pos[0], it.pos[1], it.pos[2]])
        current = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
        model.geom_pos[gid] += target - current
