"""The 13 named procedural indoor scenes (5 seen, 8 novel), the extra training scenes
``proc_apartment_K`` and ``proc_dr_K`` (split ``train-extra``) and ``procedural:STYLE:SEED``.

A scene is plain data (:class:`SceneSpec`): the floor rectangle, the walls and their doorways,
the rooms, the furniture as boxes, cylinders and miniworld meshes, the materials and the lights.
``stereonav.sim.builder`` turns it into a ``mujoco.MjSpec``. Generation is deterministic: the
same name always gives the same spec (``numpy.random.default_rng`` seeded from the name's seed).

Layout (floor ``[0, W] × [0, H]``, metres, z up):

* ``apartment``: the floor is cut into 3–6 rooms by binary space partitioning; every cut wall
  has one doorway (0.85–1.0 m), so the rooms form a tree and crossing the flat means detours;
  living room, bedrooms, kitchen, bathroom furniture.
* ``office``: a corridor along the long side, offices on both sides, one door each; desks and
  chairs (miniworld's office meshes), cabinets, plants.
* ``cafe``: a large hall with many small tables, columns and a counter, plus back rooms.

Every generated scene is checked while furniture is placed: the free floor, after growing the
obstacles by the robot radius plus a margin, stays one connected region, and no furniture
stands in front of a doorway.
"""

from __future__ import annotations

import functools
import math
import re
from dataclasses import asdict, dataclass, field

import numpy as np

from stereonav.constants import SPLITS  # noqa: F401 — the scene splits, one definition
from stereonav.errors import UnknownSceneError
from stereonav.geometry.robot import ROBOT_RADIUS
from stereonav.sim import assets
from stereonav.sim.raster import Footprint, free_components, inflate, rasterize

STYLES: tuple[str, ...] = ("apartment", "office", "cafe")

# name -> (split, style, seed). Seen and novel scenes use disjoint seeds (held-out layouts),
# disjoint texture and mesh pools (see ``assets``), and the novel split adds two other styles.
_NAMED: dict[str, tuple[str, str, int]] = {
    "apartment_0": ("seen", "apartment", 1000),
    "apartment_1": ("seen", "apartment", 1006),
    "apartment_2": ("seen", "apartment", 1002),
    "apartment_3": ("seen", "apartment", 1003),
    "apartment_4": ("seen", "apartment", 1004),
    "apartment_5": ("novel", "apartment", 2000),
    "apartment_6": ("novel", "apartment", 2001),
    "apartment_7": ("novel", "apartment", 2002),
    "apartment_8": ("novel", "apartment", 2003),
    "office_0": ("novel", "office", 2100),
    "office_1": ("novel", "office", 2101),
    "cafe_0": ("novel", "cafe", 2200),
    "cafe_1": ("novel", "cafe", 2201),
}
SCENE_NAMES: dict[str, str] = {name: split for name, (split, _, _) in _NAMED.items()}

EXTRA_SPLIT = "train-extra"
"""Split of the extra training scenes (:data:`EXTRA_FAMILIES`): the seen scenes' style, layouts of
their own (the paper's protocol is the 5 seen)."""
EXTRA_STYLE = "apartment"  # the seen scenes' only style
EXTRA_SEED_BASE = 10_000
"""``proc_apartment_K`` is generated from seed 10 000 + K (K < 10 000): far from every named
scene's seed (1000–2201), so no extra scene repeats a seen or a novel layout."""
EXTRA_MAX = 10_000

DR_SEED_BASE = 20_000
"""``proc_dr_K`` is generated from seed 20 000 + K: far from every other scene's seed."""


@dataclass(frozen=True)
class ExtraFamily:
    """A family of extra training scenes ``{prefix}K`` (K < :data:`EXTRA_MAX`): the seen style,
    split :data:`EXTRA_SPLIT`, seed ``seed_base + K``, assets from ``pool``."""

    prefix: str
    seed_base: int
    pool: str
    what: str
    """How errors name the family's scenes."""


EXTRA_FAMILIES: dict[str, ExtraFamily] = {
    # layouts of their own with the seen look (the "scene diversity" lever)
    "extra": ExtraFamily(f"proc_{EXTRA_STYLE}_", EXTRA_SEED_BASE, "seen", "extra"),
    # the same with a randomised look (:data:`assets.RANDOM_POOL`; the "appearance diversity" lever, docs/training.md)
    "dr": ExtraFamily("proc_dr_", DR_SEED_BASE, assets.RANDOM_POOL, "randomised"),
}
"""``collect --scenes FAMILY:N`` → the first N scenes of a family."""

POOLS: tuple[str, ...] = SPLITS + (assets.RANDOM_POOL,)
"""Asset pools of ``procedural:STYLE:SEED:POOL``."""


def extra_scene_names(n: int, family: str = "extra") -> list[str]:
    """The first ``n`` scenes of an :data:`EXTRA_FAMILIES` family: ``proc_apartment_0`` …
    ``proc_apartment_{n-1}`` for ``extra``, ``proc_dr_0`` … for ``dr``."""
    f = EXTRA_FAMILIES[family]
    if not 0 <= n <= EXTRA_MAX:
        raise ValueError(f"the number of {f.what} scenes must be in 0..{EXTRA_MAX}, got {n}")
    return [f"{f.prefix}{k}" for k in range(n)]

CEILING_HEIGHT = 2.6
EXTERIOR_WALL = 0.15  # thickness, metres
INTERIOR_WALL = 0.1
DOOR_HEIGHT = 2.1
MIN_ROOM_SIDE = 2.3
OFFICE_ROW_DEPTH = 2.4  # the shallowest row of offices either side of an office floor's corridor
ROBOT_CLEARANCE = ROBOT_RADIUS + 0.05  # robot radius + margin: free space must stay connected at this inflation
MAP_RESOLUTION = 0.05
DOOR_KEEPOUT = 0.9  # metres in front of a doorway (both sides) kept clear of furniture


@dataclass(frozen=True)
class Material:
    """A render material: a miniworld texture (``texture``) tinted by ``rgba``, or plain ``rgba``.

    ``texture`` is a name under ``miniworld/textures`` (``"brick_wall_1"``), or ``"mesh:NAME"``
    for a mesh's own ``meshes/NAME.png``. ``cube`` textures go on boxes and cylinders (2-D ones
    streak on their vertical faces), 2-D ones on planes and meshes. ``texrepeat`` is repeats per
    metre for planes (``texuniform``) and the cube texture's repeat otherwise.
    """

    name: str
    texture: str | None = None
    cube: bool = True
    rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)
    texrepeat: tuple[float, float] = (1.0, 1.0)
    texuniform: bool = False
    specular: float = 0.2
    shininess: float = 0.2
    emission: float = 0.0


@dataclass(frozen=True)
class Item:
    """One geom of the scene.

    ``kind``: ``"box"`` (``size`` = half sizes), ``"cylinder"`` (``size`` = (radius, radius, half
    height)), or ``"mesh"`` (the miniworld mesh ``mesh``; ``size`` = half sizes of its scaled
    bounding box; ``pos`` z is its bottom). ``collide`` geoms are obstacles for the robot (and the
    occupancy map); ``visible`` ones are rendered (an invisible collider is a proxy for a
    detailed visual part, e.g. the footprint of a table or a mesh).
    """

    label: str
    kind: str
    pos: tuple[float, float, float]
    size: tuple[float, float, float]
    yaw: float = 0.0
    material: str = ""
    collide: bool = True
    visible: bool = True
    mesh: str = ""


@dataclass(frozen=True)
class Wall:
    """A wall's centre line: along x (``axis="x"``, at y = ``c``) or along y (at x = ``c``),
    from ``lo`` to ``hi``."""

    axis: str
    c: float
    lo: float
    hi: float


@dataclass(frozen=True)
class Door:
    """A doorway in a wall: opening of ``width`` centred at ``center`` along the wall's axis."""

    axis: str
    c: float
    center: float
    width: float

    @property
    def xy(self) -> tuple[float, float]:
        return (self.center, self.c) if self.axis == "x" else (self.c, self.center)


@dataclass(frozen=True)
class Room:
    label: str
    rect: tuple[float, float, float, float]
    """(x_min, x_max, y_min, y_max) between the wall centre lines."""
    floor_material: str

    @property
    def area(self) -> float:
        x0, x1, y0, y1 = self.rect
        return (x1 - x0) * (y1 - y0)


@dataclass(frozen=True)
class SceneSpec:
    """Everything needed to build one scene, as plain data."""

    name: str
    split: str
    """``seen``, ``novel``, ``train-extra`` (``proc_apartment_K``, ``proc_dr_K``) or ``procedural``."""
    style: str
    seed: int
    bounds: tuple[float, float, float, float]
    """(x_min, x_max, y_min, y_max) of the floor, metres."""
    rooms: int
    ceiling_height: float = CEILING_HEIGHT
    room_list: tuple[Room, ...] = ()
    walls: tuple[Wall, ...] = ()
    doors: tuple[Door, ...] = ()
    items: tuple[Item, ...] = ()
    materials: tuple[Material, ...] = ()
    lights: tuple[tuple[float, float, float], ...] = ()
    wall_material: str = "wall"
    ceiling_material: str = "ceiling"
    textures_used: tuple[str, ...] = field(default=())
    meshes_used: tuple[str, ...] = field(default=())

    @property
    def size(self) -> tuple[float, float]:
        x0, x1, y0, y1 = self.bounds
        return (x1 - x0, y1 - y0)

    def footprints(self) -> list[Footprint]:
        """Top-down prisms of every colliding item (walls and furniture)."""
        out = []
        for it in self.items:
            if not it.collide:
                continue
            z0 = it.pos[2] - it.size[2] if it.kind != "mesh" else it.pos[2]
            z1 = it.pos[2] + it.size[2] if it.kind != "mesh" else it.pos[2] + 2 * it.size[2]
            kind = "cylinder" if it.kind == "cylinder" else "box"
            out.append(Footprint(kind, it.pos[0], it.pos[1], it.size[0], it.size[1], it.yaw, z0, z1))
        return out

    def occupancy(self, resolution: float = MAP_RESOLUTION, z_band=(0.05, 0.55)) -> tuple[np.ndarray, tuple[float, float]]:
        """Analytic top-down obstacle map of the layout (rows along +y, cols along +x) and its origin."""
        return rasterize(self.footprints(), self.bounds, resolution, z_band)

    def summary(self) -> dict:
        w, h = self.size
        return {
            "name": self.name,
            "split": self.split,
            "style": self.style,
            "seed": self.seed,
            "width_m": round(w, 2),
            "depth_m": round(h, 2),
            "area_m2": round(w * h, 1),
            "rooms": self.rooms,
            "doors": len(self.doors),
            "objects": sum(1 for it in self.items if it.collide and it.label not in ("wall", "lintel", "column")),
            "lights": len(self.lights),
        }

    def to_dict(self) -> dict:
        return asdict(self)


# --------------------------------------------------------------------------------------------
# public API


def scenes_for_split(split: str) -> list[str]:
    """Names of the scenes of a split: ``"seen"``, ``"novel"`` or ``"all"`` (stable order)."""
    if split == "all":
        return list(SCENE_NAMES)
    if split not in ("seen", "novel"):
        raise UnknownSceneError(f"unknown split {split!r}: expected one of {', '.join(SPLITS)}")
    return [n for n, s in SCENE_NAMES.items() if s == split]


def list_scenes() -> list[SceneSpec]:
    """The 13 named scenes, seen first."""
    return [get_scene(n) for n in SCENE_NAMES]


def _unknown(message: str) -> UnknownSceneError:
    return UnknownSceneError(
        f"{message}. Known scenes: {', '.join(SCENE_NAMES)}; extra training scenes proc_{EXTRA_STYLE}_K "
        f"(K < {EXTRA_MAX}); or procedural:STYLE:SEED with STYLE in {', '.join(STYLES)} (e.g. procedural:office:1234)"
    )


def get_scene(name: str) -> SceneSpec:
    """A named scene, ``proc_apartment_K``, ``proc_dr_K``, or ``procedural:STYLE:SEED[:POOL]``
    (POOL = seen|novel|all textures and meshes, default all, or random: :data:`assets.RANDOM_POOL`). Raises :class:`UnknownSceneError` listing the valid names."""
    if not isinstance(name, str):
        raise _unknown(f"scene must be a name string, got {type(name).__name__}")
    if name in _NAMED:
        split, style, seed = _NAMED[name]
        return _generate(name, split, style, seed, split)
    for family in EXTRA_FAMILIES.values():
        extra = re.fullmatch(rf"{family.prefix}(\d+)", name)
        if extra is not None:
            k = int(extra.group(1))
            if k >= EXTRA_MAX or name != f"{family.prefix}{k}":  # one name per scene: no leading zeros
                raise _unknown(f"{family.what} scene {name!r}: expected {family.prefix}K with K in 0..{EXTRA_MAX - 1}")
            return _generate(name, EXTRA_SPLIT, EXTRA_STYLE, family.seed_base + k, family.pool)
    if name.startswith("procedural:"):
        parts = name.split(":")
        if len(parts) not in (3, 4):
            raise _unknown(f"malformed procedural scene {name!r} (expected procedural:STYLE:SEED)")
        style = parts[1]
        if style not in STYLES:
            raise _unknown(f"unknown scene style {style!r} in {name!r}")
        try:
            seed = int(parts[2])
        except ValueError:
            raise _unknown(f"procedural scene seed must be an integer, got {parts[2]!r} in {name!r}") from None
        if seed < 0:
            raise _unknown(f"procedural scene seed must be 0 or more, got {seed} in {name!r}")
        pool = parts[3] if len(parts) == 4 else "all"
        if pool not in POOLS:
            raise _unknown(f"unknown asset pool {pool!r} in {name!r} (expected one of {', '.join(POOLS)})")
        return _generate(name, "procedural", style, seed, pool)
    raise _unknown(f"unknown scene {name!r}")


# --------------------------------------------------------------------------------------------
# generation


@functools.lru_cache(maxsize=64)
def _generate(name: str, split: str, style: str, seed: int, pool: str) -> SceneSpec:
    rng = np.random.default_rng([seed, STYLES.index(style)])
    gen = _Generator(rng, style, pool)
    return gen.build(name, split, seed)


def _pool(pool: str, role: str) -> tuple[str, ...]:
    """The photo textures of ``role`` in ``pool`` (the random pool adds procedural ones per scene:
    :meth:`_Generator.textures_for`)."""
    if pool == assets.RANDOM_POOL:
        return assets.TEXTURES["seen"][role] + (assets.SPARE_TEXTURES if role != "ceiling" else ())
    if pool == "all":
        return assets.TEXTURES["seen"][role] + tuple(t for t in assets.TEXTURES["novel"][role] if t not in assets.TEXTURES["seen"][role])
    return assets.TEXTURES[pool][role]


def _mesh_pool(pool: str) -> tuple[str, ...]:
    if pool == assets.RANDOM_POOL:
        return assets.MESH_SPLIT["seen"]
    if pool == "all":
        return assets.MESH_SPLIT["seen"] + assets.MESH_SPLIT["novel"]
    return assets.MESH_SPLIT[pool]


def _r(v: float) -> float:
    """Round layout numbers so specs print and compare cleanly (mm)."""
    return round(float(v), 3)


class _Generator:
    """Builds one scene; all randomness comes from ``rng``."""

    def __init__(self, rng: np.random.Generator, style: str, pool: str):
        self.rng = rng
        self.style = style
        self.pool = pool
        self.materials: dict[str, Material] = {}
        self.items: list[Item] = []
        self.walls: list[Wall] = []
        self.doors: list[Door] = []
        self.rooms: list[Room] = []
        self.lights: list[tuple[float, float, float]] = []
        self.textures_used: set[str] = set()
        self.meshes_used: set[str] = set()
        self.randomised = pool == assets.RANDOM_POOL
        # drawn only for the random pool, so every other pool's scenes keep their layouts
        self._procedural = {role: tuple(assets.random_builtin_texture(rng) for _ in range(6))
                            for role in assets.TEXTURES["seen"]} if self.randomised else {}

    # -- helpers ------------------------------------------------------------------------------
    def choice(self, seq):
        return seq[int(self.rng.integers(len(seq)))]

    def uniform(self, lo: float, hi: float) -> float:
        return float(self.rng.uniform(lo, hi))

    def material(self, name: str, texture: str | None = None, **kw) -> str:
        if name not in self.materials:
            if self.randomised and texture is not None and not texture.startswith("mesh:"):
                kw["rgba"] = self._random_tint(kw.get("rgba", (1.0, 1.0, 1.0, 1.0)))
                if not kw.get("texuniform"):
                    repeat = self.uniform(0.5, 3.0)
                    kw["texrepeat"] = (repeat, repeat)
            self.materials[name] = Material(name, texture, **kw)
            if texture:
                self.textures_used.add(texture)
        return name

    def textures_for(self, role: str) -> tuple[str, ...]:
        """The textures this scene draws ``role`` from: its pool's photos, and in the random pool
        the scene's own procedural ones."""
        return _pool(self.pool, role) + self._procedural.get(role, ())

    def texture(self, role: str) -> str:
        return self.choice(self.textures_for(role))

    def _random_tint(self, rgba: tuple[float, float, float, float]) -> tuple[float, float, float, float]:
        """A random colour cast and brightness on top of ``rgba`` (the random pool only)."""
        gain = self.uniform(0.6, 1.0)
        r, g, b = (_r(min(1.0, c * gain * self.uniform(0.75, 1.0))) for c in rgba[:3])
        return (r, g, b, rgba[3])

    # -- layout -------------------------------------------------------------------------------
    def build(self, name: str, split: str, seed: int) -> SceneSpec:
        style = self.style
        if style == "apartment":
            w, h = self.uniform(6.5, 10.0), self.uniform(6.0, 9.5)
        elif style == "office":
            w, h = self.uniform(8.5, 10.0), self.uniform(6.5, 8.0)
        else:
            w, h = self.uniform(7.5, 10.0), self.uniform(6.5, 9.0)
        w, h = round(w, 1), round(h, 1)
        self.bounds = (0.0, w, 0.0, h)
        inner = (EXTERIOR_WALL, w - EXTERIOR_WALL, EXTERIOR_WALL, h - EXTERIOR_WALL)

        wall_tex = self.texture("wall")
        self.material("wall", wall_tex, cube=True, rgba=self._tint(0.9, 1.0), texrepeat=(1.0, 1.0))
        self.material("ceiling", self.texture("ceiling"), cube=True, texrepeat=(1.0, 1.0))

        if style == "office":
            rects, labels = self._office_layout(inner)
        else:
            n = int(np.clip(round(w * h / 14.0) + self.rng.integers(-1, 2), 4, 6))
            if style == "cafe":
                n = int(self.rng.integers(3, 5))
            rects = self._bsp(inner, n, hall_first=(style == "cafe"))
            labels = self._room_labels(rects)
            self._place_doors()

        floors = self.textures_for("floor")
        for rect, label in zip(rects, labels):
            tex = self.choice(floors)
            mat = self.material(f"floor_{tex}", tex, cube=False, texrepeat=(0.5, 0.5), texuniform=True, specular=0.3)
            x0, x1, y0, y1 = rect
            self.rooms.append(Room(label, (_r(x0), _r(x1), _r(y0), _r(y1)), mat))

        self._wall_items(inner)
        self._base = rasterize(self._footprints(), self.bounds, MAP_RESOLUTION)[0]
        for room in self.rooms:
            self._furnish(room)
        self._lights()

        return SceneSpec(
            name=name,
            split=split,
            style=style,
            seed=seed,
            bounds=self.bounds,
            rooms=len(self.rooms),
            room_list=tuple(self.rooms),
            walls=tuple(self.walls),
            doors=tuple(self.doors),
            items=tuple(self.items),
            materials=tuple(self.materials[k] for k in sorted(self.materials)),
            lights=tuple(self.lights),
            textures_used=tuple(sorted(self.textures_used)),
            meshes_used=tuple(sorted(self.meshes_used)),
        )

    def _tint(self, lo: float, hi: float) -> tuple[float, float, float, float]:
        base = self.uniform(lo, hi)
        r, g, b = (_r(min(1.0, base * self.uniform(0.92, 1.08))) for _ in range(3))
        return (r, g, b, 1.0)

    def _bsp(self, inner, n: int, hall_first: bool) -> list[tuple[float, float, float, float]]:
        """Cut ``inner`` into ``n`` rooms; each cut is a wall (recorded in ``self.walls``)."""
        leaves = [inner]
        hall = None  # the cafe's hall is cut off first and never cut again
        for k in range(n - 1):
            order = sorted(range(len(leaves)), key=lambda i: -(leaves[i][1] - leaves[i][0]) * (leaves[i][3] - leaves[i][2]))
            for i in order:
                if leaves[i] == hall:
                    continue
                x0, x1, y0, y1 = leaves[i]
                wx, wy = x1 - x0, y1 - y0
                axes = [a for a, L in (("v", wx), ("h", wy)) if L >= 2 * MIN_ROOM_SIDE]
                if not axes:
                    continue
                if len(axes) == 2 and max(wx, wy) / min(wx, wy) < 1.3:
                    axis = self.choice(axes)
                else:
                    axis = "v" if wx >= wy else "h"
                lo, hi = (x0, x1) if axis == "v" else (y0, y1)
                if hall_first and k == 0:
                    frac = self.uniform(0.58, 0.68)
                    cut = lo + frac * (hi - lo) if self.rng.random() < 0.5 else hi - frac * (hi - lo)
                    cut = float(np.clip(cut, lo + MIN_ROOM_SIDE, hi - MIN_ROOM_SIDE))
                else:
                    cut = self.uniform(lo + MIN_ROOM_SIDE, hi - MIN_ROOM_SIDE)
                cut = round(cut, 2)
                if axis == "v":
                    self.walls.append(Wall("y", cut, y0, y1))
                    a, b = (x0, cut, y0, y1), (cut, x1, y0, y1)
                else:
                    self.walls.append(Wall("x", cut, x0, x1))
                    a, b = (x0, x1, y0, cut), (x0, x1, cut, y1)
                leaves[i : i + 1] = [a, b]
                if hall_first and k == 0:
                    hall = max((a, b), key=lambda r: (r[1] - r[0]) * (r[3] - r[2]))
                break
            else:
                break
        return leaves

    def _junctions(self, wall: Wall) -> list[float]:
        """Positions along ``wall`` where another (perpendicular) wall meets it."""
        out = []
        for other in self.walls:
            if other.axis == wall.axis:
                continue
            if wall.lo - 1e-6 <= other.c <= wall.hi + 1e-6 and (abs(other.lo - wall.c) < 1e-6 or abs(other.hi - wall.c) < 1e-6):
                out.append(other.c)
        return out

    def _door_spot(self, wall: Wall, width: float, lo: float | None = None, hi: float | None = None, avoid=()) -> float | None:
        """A door centre on ``wall`` (optionally within [lo, hi]) clear of junctions and ``avoid``."""
        m = width / 2.0 + INTERIOR_WALL / 2.0 + 0.15
        lo = wall.lo if lo is None else lo
        hi = wall.hi if hi is None else hi
        intervals = [(lo + m, hi - m)]
        for j in list(self._junctions(wall)) + list(avoid):
            nxt = []
            for a, b in intervals:
                if j - m > a:
                    nxt.append((a, min(b, j - m)))
                if j + m < b:
                    nxt.append((max(a, j + m), b))
            intervals = [(a, b) for a, b in nxt if b > a]
        if not intervals:
            return None
        lengths = np.array([b - a for a, b in intervals])
        k = int(self.rng.choice(len(intervals), p=lengths / lengths.sum()))
        a, b = intervals[k]
        return round(self.uniform(a, b), 2)

    def _place_doors(self) -> None:
        for wall in self.walls:
            width = round(self.uniform(0.85, 1.0), 2)
            spot = self._door_spot(wall, width)
            if spot is None:  # cannot happen with MIN_ROOM_SIDE, but never leave a room unreachable
                spot = round((wall.lo + wall.hi) / 2.0, 2)
            self.doors.append(Door(wall.axis, wall.c, spot, width))

    def _office_layout(self, inner):
        x0, x1, y0, y1 = inner
        depth, row = y1 - y0, OFFICE_ROW_DEPTH
        corridor = round(self.uniform(1.4, 1.7), 2)
        if depth - corridor < 2 * row:  # a shallow building narrows its corridor, never its offices
            corridor = math.floor((depth - 2 * row) * 100) / 100
        south = round(self.uniform(row, max(row, depth - corridor - row)), 2)
        yc0, yc1 = y0 + south, y0 + south + corridor
        self.walls += [Wall("x", yc0, x0, x1), Wall("x", yc1, x0, x1)]
        rects, labels = [], []
        for _side, (ya, yb), corridor_wall in (("s", (y0, yc0), 0), ("n", (yc1, y1), 1)):
            xs = [x0]
            open_plan = self.rng.random() < 0.35
            while not open_plan and x1 - xs[-1] > 2 * 2.5:
                xs.append(round(xs[-1] + self.uniform(2.5, 3.6), 2))
                if x1 - xs[-1] < 2.5:
                    xs.pop()
                    break
            xs.append(x1)
            for xa, xb in zip(xs[:-1], xs[1:]):
                rects.append((xa, xb, ya, yb))
                labels.append("meeting" if open_plan else "office")
            for xm in xs[1:-1]:
                self.walls.append(Wall("y", xm, ya, yb))
            wall = self.walls[corridor_wall]
            for xa, xb in zip(xs[:-1], xs[1:]):
                width = round(self.uniform(0.85, 1.0), 2)
                spot = self._door_spot(wall, width, xa, xb)
                if spot is None:
                    spot = round((xa + xb) / 2, 2)
                self.doors.append(Door("x", wall.c, spot, width))
        rects.append((x0, x1, yc0, yc1))
        labels.append("corridor")
        return rects, labels

    def _room_labels(self, rects) -> list[str]:
        order = sorted(range(len(rects)), key=lambda i: -(rects[i][1] - rects[i][0]) * (rects[i][3] - rects[i][2]))
        if self.style == "cafe":
            names = ["hall", "kitchen", "storage", "restroom"]
        else:
            names = ["living", "bedroom", "kitchen", "bedroom", "bathroom", "study"]
        labels = [""] * len(rects)
        for rank, i in enumerate(order):
            labels[i] = names[rank % len(names)]
        return labels

    # -- geometry -------------------------------------------------------------------------------
    def _wall_items(self, inner) -> None:
        w, h = self.bounds[1], self.bounds[3]
        zc, hz = CEILING_HEIGHT / 2.0, CEILING_HEIGHT / 2.0
        e = EXTERIOR_WALL / 2.0
        for x, y, hx, hy in ((w / 2, e, w / 2, e), (w / 2, h - e, w / 2, e), (e, h / 2, e, h / 2 - 2 * e), (w - e, h / 2, e, h / 2 - 2 * e)):
            self.items.append(Item("wall", "box", (_r(x), _r(y), zc), (_r(hx), _r(hy), hz), 0.0, "wall"))
        t = INTERIOR_WALL / 2.0
        for wall in self.walls:
            doors = sorted((d for d in self.doors if d.axis == wall.axis and abs(d.c - wall.c) < 1e-6 and wall.lo <= d.center <= wall.hi), key=lambda d: d.center)
            cuts = [wall.lo - t]
            for d in doors:
                cuts += [d.center - d.width / 2, d.center + d.width / 2]
            cuts.append(wall.hi + t)
            for a, b in zip(cuts[0::2], cuts[1::2]):
                if b - a > 1e-3:
                    self._wall_box(wall, a, b, 0.0, CEILING_HEIGHT, "wall")
            for d in doors:
                self._wall_box(wall, d.center - d.width / 2, d.center + d.width / 2, DOOR_HEIGHT, CEILING_HEIGHT, "lintel")

    def _wall_box(self, wall: Wall, a: float, b: float, z0: float, z1: float, label: str) -> None:
        t = INTERIOR_WALL / 2.0
        mid, half = (a + b) / 2.0, (b - a) / 2.0
        zc, hz = (z0 + z1) / 2.0, (z1 - z0) / 2.0
        if wall.axis == "x":
            pos, size = (mid, wall.c, zc), (half, t, hz)
        else:
            pos, size = (wall.c, mid, zc), (t, half, hz)
        px, py, pz = pos
        sx, sy, sz = size
        self.items.append(Item(label, "box", (_r(px), _r(py), _r(pz)), (_r(sx), _r(sy), _r(sz)), 0.0, "wall"))

    def _footprints(self, items=None) -> list[Footprint]:
        spec = SceneSpec("tmp", "tmp", self.style, 0, self.bounds, 0, items=tuple(self.items if items is None else items))
        return spec.footprints()

    def _keepouts(self) -> list[tuple[float, float, float, float]]:
        out = []
        for d in self.doors:
            hw = d.width / 2.0 + 0.15
            if d.axis == "x":
                out.append((d.center - hw, d.center + hw, d.c - DOOR_KEEPOUT, d.c + DOOR_KEEPOUT))
            else:
                out.append((d.c - DOOR_KEEPOUT, d.c + DOOR_KEEPOUT, d.center - hw, d.center + hw))
        return out

    # -- furniture ------------------------------------------------------------------------------
    def _furnish(self, room: Room) -> None:
        x0, x1, y0, y1 = room.rect
        t = INTERIOR_WALL / 2.0 + 0.02
        inner = (x0 + t, x1 - t, y0 + t, y1 - t)
        catalogue = _CATALOGUE[(self.style, room.label)] if (self.style, room.label) in _CATALOGUE else _CATALOGUE[(self.style, "*")]
        area = room.area
        density = {"apartment": 0.22, "office": 0.28, "cafe": 0.36}[self.style]
        if room.label == "corridor":
            density = 0.08
        target = max(2, int(round(area * density)))
        placed, attempts = 0, 0
        if room.label != "corridor":
            self._paintings(room, inner)
        while placed < target and attempts < target * 8:
            attempts += 1
            kind, weight_wall = self.choice(catalogue)
            if self._try_place(kind, inner, against_wall=self.rng.random() < weight_wall):
                placed += 1

    def _try_place(self, kind: str, inner, against_wall: bool) -> bool:
        build = _BUILDERS[kind]
        hw, hd = build(self, None, 0.0, 0.0, 0.0)  # footprint query
        x0, x1, y0, y1 = inner
        if against_wall:
            side = int(self.rng.integers(4))
            yaw = (0.0, math.pi, -math.pi / 2, math.pi / 2)[side]
            ex, ey = (hw, hd) if side < 2 else (hd, hw)
            if x1 - x0 < 2 * ex or y1 - y0 < 2 * ey:
                return False
            if side == 0:
                x, y = self.uniform(x0 + ex, x1 - ex), y0 + ey
            elif side == 1:
                x, y = self.uniform(x0 + ex, x1 - ex), y1 - ey
            elif side == 2:
                x, y = x0 + ex, self.uniform(y0 + ey, y1 - ey)
            else:
                x, y = x1 - ex, self.uniform(y0 + ey, y1 - ey)
        else:
            yaw = self.choice((0.0, math.pi / 2, math.pi, -math.pi / 2)) + (self.uniform(-0.4, 0.4) if kind in _FREE_YAW else 0.0)
            c, s = abs(math.cos(yaw)), abs(math.sin(yaw))
            ex, ey = c * hw + s * hd, s * hw + c * hd
            margin = 0.1
            if x1 - x0 < 2 * (ex + margin) or y1 - y0 < 2 * (ey + margin):
                return False
            x, y = self.uniform(x0 + ex + margin, x1 - ex - margin), self.uniform(y0 + ey + margin, y1 - ey - margin)
        box = (x - ex, x + ex, y - ey, y + ey)
        for k in self._keepouts():
            if box[0] < k[1] and box[1] > k[0] and box[2] < k[3] and box[3] > k[2]:
                return False
        for other in getattr(self, "_boxes", []):
            g = 0.05
            if box[0] < other[1] + g and box[1] > other[0] - g and box[2] < other[3] + g and box[3] > other[2] - g:
                return False
        new_items = build(self, [], _r(x), _r(y), round(yaw, 4))
        grid = self._base | rasterize(self._footprints(new_items), self.bounds, MAP_RESOLUTION)[0]
        _, n = free_components(inflate(grid, ROBOT_CLEARANCE, MAP_RESOLUTION))
        if n != 1:
            return False
        self._base = grid
        self.items += new_items
        self._boxes = getattr(self, "_boxes", []) + [box]
        return True

    def _paintings(self, room: Room, inner) -> None:
        """Framed portraits on the walls (visual only: thin, high up, never an obstacle)."""
        if self.pool == "all":
            names = assets.portraits("seen") + assets.portraits("novel")
        else:
            names = assets.portraits(self.pool)
        x0, x1, y0, y1 = room.rect
        bx0, bx1, by0, by1 = EXTERIOR_WALL, self.bounds[1] - EXTERIOR_WALL, EXTERIOR_WALL, self.bounds[3] - EXTERIOR_WALL

        def off(edge: float, outer: float) -> float:  # wall surface offset from the room edge
            return 0.012 + (0.0 if abs(edge - outer) < 1e-6 else INTERIOR_WALL / 2.0)

        for _ in range(int(self.rng.integers(0, 3))):
            side = int(self.rng.integers(4))
            pw, ph = self.uniform(0.2, 0.35), self.uniform(0.25, 0.4)
            z = self.uniform(1.4, 1.65)
            if side < 2:
                if x1 - x0 < 2 * pw + 0.6:
                    continue
                x = self.uniform(x0 + pw + 0.3, x1 - pw - 0.3)
                y, yaw = (y0 + off(y0, by0) if side == 0 else y1 - off(y1, by1)), 0.0
            else:
                if y1 - y0 < 2 * pw + 0.6:
                    continue
                y = self.uniform(y0 + pw + 0.3, y1 - pw - 0.3)
                x, yaw = (x0 + off(x0, bx0) if side == 2 else x1 - off(x1, bx1)), math.pi / 2
            if any(abs(d.xy[0] - x) < d.width / 2 + pw + 0.1 and abs(d.xy[1] - y) < d.width / 2 + pw + 0.1 for d in self.doors):
                continue
            tex = self.choice(names)
            mat = self.material(f"painting_{tex.split('/')[-1]}", tex, cube=True)
            self.items.append(Item("painting", "box", (_r(x), _r(y), _r(z)), (_r(pw), 0.01, _r(ph)), yaw, mat, collide=False))

    def _lights(self) -> None:
        for room in sorted(self.rooms, key=lambda r: -r.area):
            x0, x1, y0, y1 = room.rect
            n = 2 if room.area > 18 and len(self.lights) < 7 else 1
            for k in range(n):
                if len(self.lights) >= 8:
                    return
                if n == 1:
                    x, y = (x0 + x1) / 2, (y0 + y1) / 2
                elif x1 - x0 > y1 - y0:
                    x, y = x0 + (x1 - x0) * (k + 0.5) / 2, (y0 + y1) / 2
                else:
                    x, y = (x0 + x1) / 2, y0 + (y1 - y0) * (k + 0.5) / 2
                self.lights.append((_r(x), _r(y), CEILING_HEIGHT - 0.2))
                lamp = self.material("lamp", None, cube=True, rgba=(1.0, 0.97, 0.9, 1.0), emission=0.9)
                self.items.append(Item("lamp", "cylinder", (_r(x), _r(y), CEILING_HEIGHT - 0.03), (0.18, 0.18, 0.03), 0.0, lamp, collide=False))

    # -- materials for furniture ----------------------------------------------------------------
    def wood(self) -> str:
        if self.randomised:
            return self.furniture_tex()
        tex = self.choice(tuple(t for t in _pool(self.pool, "furniture") if t.startswith("wood")) or ("wood_1",))
        return self.material(f"wood_{tex}", tex, cube=True, texrepeat=(1.0, 1.0))

    def furniture_tex(self) -> str:
        tex = self.choice(self.textures_for("furniture"))
        return self.material(f"furn_{tex}", tex, cube=True, texrepeat=(1.0, 1.0))

    def cardboard(self) -> str:
        if self.randomised:
            return self.furniture_tex()
        options = tuple(t for t in _pool(self.pool, "furniture") if t.startswith("cardboard")) or ("cardboard_1",)
        tex = self.choice(options)
        return self.material(f"box_{tex}", tex, cube=True, texrepeat=(1.0, 1.0))

    def fabric(self) -> str:
        palette = ((0.55, 0.2, 0.2), (0.2, 0.3, 0.55), (0.25, 0.45, 0.3), (0.6, 0.55, 0.45), (0.35, 0.35, 0.38), (0.7, 0.5, 0.2))
        k = int(self.rng.integers(len(palette)))
        return self.material(f"fabric_{k}", None, cube=True, rgba=palette[k] + (1.0,), specular=0.05)

    def metal(self) -> str:
        return self.material("metal", None, cube=True, rgba=(0.6, 0.62, 0.65, 1.0), specular=0.6, shininess=0.6)

    def mesh_material(self, mesh: str) -> str:
        a = assets.MESHES[mesh]
        if a.texture:
            return self.material(f"mesh_{mesh}", f"mesh:{a.texture}", cube=False)
        return self.material(f"mesh_{mesh}", None, cube=False, rgba=a.rgba)

    def has_mesh(self, mesh: str) -> bool:
        return mesh in _mesh_pool(self.pool)


# ------------------------------------------------------------------------------------------------
# furniture builders: f(gen, out, x, y, yaw) -> list[Item]; called with out=None they return the
# footprint half sizes (half width along the wall, half depth away from it) for placement.


def _part(x, y, yaw, ox, oy, z, hx, hy, hz, label, mat, collide=False, visible=True, kind="box") -> Item:
    c, s = math.cos(yaw), math.sin(yaw)
    return Item(label, kind, (_r(x + c * ox - s * oy), _r(y + s * ox + c * oy), _r(z)), (_r(hx), _r(hy), _r(hz)), yaw, mat, collide, visible)


def _collider(x, y, yaw, hw, hd, height, label) -> Item:
    return _part(x, y, yaw, 0, 0, height / 2, hw, hd, height / 2, label, "", collide=True, visible=False)


def _mesh(gen, x, y, yaw, name, label, collide=True) -> list[Item]:
    hw, hd = assets.mesh_footprint(name)
    h = assets.MESHES[name].height
    gen.meshes_used.add(name)
    items = [Item(label, "mesh", (_r(x), _r(y), 0.0), (_r(hw), _r(hd), _r(h / 2)), yaw, gen.mesh_material(name), False, True, name)]
    if collide:
        items.append(_collider(x, y, yaw, hw, hd, h, label))
    return items


def _bed(gen, out, x, y, yaw):
    hw, hd = 0.75, 1.0
    if out is None:
        return hw, hd
    frame, sheet = gen.wood(), gen.fabric()
    return [
        _part(x, y, yaw, 0, 0, 0.2, hw, hd, 0.2, "bed", frame, collide=True),
        _part(x, y, yaw, 0, 0.05, 0.48, hw - 0.03, hd - 0.1, 0.08, "bed", sheet),
        _part(x, y, yaw, 0, -hd + 0.04, 0.55, hw, 0.04, 0.55, "bed", frame),
    ]


def _sofa(gen, out, x, y, yaw):
    hw, hd = 1.0, 0.45
    if out is None:
        return hw, hd
    cloth = gen.fabric()
    return [
        _part(x, y, yaw, 0, 0, 0.22, hw, hd, 0.22, "sofa", cloth, collide=True),
        _part(x, y, yaw, 0, -hd + 0.1, 0.5, hw, 0.1, 0.3, "sofa", cloth),
        _part(x, y, yaw, -hw + 0.1, 0, 0.34, 0.1, hd, 0.12, "sofa", cloth),
        _part(x, y, yaw, hw - 0.1, 0, 0.34, 0.1, hd, 0.12, "sofa", cloth),
    ]


def _wardrobe(gen, out, x, y, yaw):
    hw, hd = 0.5, 0.3
    if out is None:
        return hw, hd
    return [_part(x, y, yaw, 0, 0, 0.95, hw, hd, 0.95, "wardrobe", gen.wood(), collide=True)]


def _shelf(gen, out, x, y, yaw):
    hw, hd = 0.45, 0.2
    if out is None:
        return hw, hd
    mat, wood = gen.furniture_tex(), gen.wood()
    items = [_collider(x, y, yaw, hw, hd, 1.6, "shelf")]
    for k in range(4):
        items.append(_part(x, y, yaw, 0, 0, 0.05 + k * 0.5, hw, hd, 0.02, "shelf", wood))
    for sx in (-1, 1):
        items.append(_part(x, y, yaw, sx * (hw - 0.02), 0, 0.8, 0.02, hd, 0.8, "shelf", wood))
    items.append(_part(x, y, yaw, 0, -hd + 0.01, 0.8, hw, 0.01, 0.8, "shelf", mat))
    return items


def _counter(gen, out, x, y, yaw):
    hw, hd = 1.0, 0.32
    if out is None:
        return hw, hd
    return [
        _part(x, y, yaw, 0, 0, 0.44, hw, hd, 0.44, "counter", gen.furniture_tex(), collide=True),
        _part(x, y, yaw, 0, 0.02, 0.9, hw + 0.02, hd + 0.02, 0.02, "counter", gen.metal()),
    ]


def _table(gen, out, x, y, yaw, hw=0.6, hd=0.4, label="table"):
    if out is None:
        return hw, hd
    wood = gen.wood()
    items = [_collider(x, y, yaw, hw, hd, 0.76, label), _part(x, y, yaw, 0, 0, 0.74, hw, hd, 0.02, label, wood)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            items.append(_part(x, y, yaw, sx * (hw - 0.05), sy * (hd - 0.05), 0.36, 0.03, 0.03, 0.36, label, wood))
    return items


def _dining(gen, out, x, y, yaw):
    """A table with four chairs around it (one obstacle)."""
    hw, hd = 0.85, 0.75
    if out is None:
        return hw, hd
    items = _table(gen, [], x, y, yaw, 0.55, 0.4, "dining table")
    cloth = gen.fabric()
    for ox, oy in ((-0.28, 0.55), (0.28, 0.55), (-0.28, -0.55), (0.28, -0.55)):
        items.append(_part(x, y, yaw, ox, oy, 0.23, 0.2, 0.18, 0.23, "chair", cloth))
    items.append(_collider(x, y, yaw, hw - 0.2, hd, 0.9, "dining table"))
    return items


def _round_table(gen, out, x, y, yaw):
    r = 0.38
    if out is None:
        return r + 0.3, r + 0.3
    wood, metal, cloth = gen.wood(), gen.metal(), gen.fabric()
    items = [
        _part(x, y, 0.0, 0, 0, 0.74, r, r, 0.02, "cafe table", wood, kind="cylinder"),
        _part(x, y, 0.0, 0, 0, 0.37, 0.04, 0.04, 0.37, "cafe table", metal, kind="cylinder"),
        _part(x, y, 0.0, 0, 0, 0.76 / 2, r, r, 0.76 / 2, "cafe table", "", collide=True, visible=False, kind="cylinder"),
    ]
    for k in range(int(gen.rng.integers(2, 4))):
        a = yaw + k * 2 * math.pi / 3
        sx, sy = x + math.cos(a) * (r + 0.22), y + math.sin(a) * (r + 0.22)
        items.append(_part(sx, sy, 0.0, 0, 0, 0.23, 0.17, 0.17, 0.23, "stool", cloth, collide=True, kind="cylinder"))
    return items


def _booth(gen, out, x, y, yaw):
    """A free-standing booth: two benches back to back with a low partition (a long obstacle)."""
    hw, hd = 1.1, 0.55
    if out is None:
        return hw, hd
    cloth, wood = gen.fabric(), gen.wood()
    return [
        _part(x, y, yaw, 0, 0, 0.22, hw, hd, 0.22, "booth", cloth, collide=True),
        _part(x, y, yaw, 0, 0, 0.75, hw, 0.05, 0.3, "booth", wood),
    ]


def _column(gen, out, x, y, yaw):
    if out is None:
        return 0.2, 0.2
    return [_part(x, y, 0.0, 0, 0, CEILING_HEIGHT / 2, 0.2, 0.2, CEILING_HEIGHT / 2, "column", "wall", collide=True)]


def _crate(gen, out, x, y, yaw):
    if out is None:
        return 0.3, 0.3
    s = 0.2 + 0.1 * float(gen.rng.random())
    items = [_part(x, y, yaw, 0, 0, s, s, s, s, "box", gen.cardboard(), collide=True)]
    if gen.rng.random() < 0.5:
        t = s * 0.7
        items.append(_part(x, y, yaw + 0.3, 0, 0, 2 * s + t, t, t, t, "box", gen.cardboard(), collide=True))
    return items


def _plant(gen, out, x, y, yaw):
    if out is None:
        return 0.3, 0.3
    name = "tree" if gen.has_mesh("tree") else "tree_pine"
    pot = gen.material("pot", None, cube=True, rgba=(0.55, 0.3, 0.2, 1.0))
    items = [_part(x, y, 0.0, 0, 0, 0.15, 0.2, 0.2, 0.15, "plant", pot, collide=True, kind="cylinder")]
    for it in _mesh(gen, x, y, yaw, name, "plant", collide=False):
        # the plant stands in its pot: lift the mesh onto the pot's rim
        items.append(Item(it.label, it.kind, (it.pos[0], it.pos[1], 0.25), it.size, it.yaw, it.material, False, True, it.mesh))
    hw, hd = assets.mesh_footprint(name)
    items.append(_part(x, y, 0.0, 0, 0, 0.8, min(hw, hd, 0.3), min(hw, hd, 0.3), 0.8, "plant", "", collide=True, visible=False, kind="cylinder"))
    return items


def _clutter(gen, out, x, y, yaw):
    """A miniworld mesh from this scene's pool (barrel, cone, duck, ...)."""
    if out is None:
        return 0.45, 0.45
    options = tuple(m for m in _mesh_pool(gen.pool) if m not in ("office_chair", "office_desk", "tree", "tree_pine"))
    return _mesh(gen, x, y, yaw, gen.choice(options), "clutter")


def _desk(gen, out, x, y, yaw):
    """Office desk with a chair in front (miniworld meshes when available, else boxes)."""
    if gen.has_mesh("office_desk"):
        hw, hd = assets.mesh_footprint("office_desk")
        hw, hd = max(hw, hd), min(hw, hd)
    else:
        hw, hd = 0.7, 0.35
    if out is None:
        return hw, hd + 0.3
    items = []
    if gen.has_mesh("office_desk"):
        fw, fd = assets.mesh_footprint("office_desk")
        mesh_yaw = yaw + (math.pi / 2 if fw < fd else 0.0)
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = -s * (-0.3), c * (-0.3)
        items += _mesh(gen, x + dx, y + dy, mesh_yaw, "office_desk", "desk")
    else:
        c, s = math.cos(yaw), math.sin(yaw)
        items += _table(gen, [], x - s * (-0.3), y + c * (-0.3), yaw, hw, hd, "desk")
    c, s = math.cos(yaw), math.sin(yaw)
    cx, cy = x - s * (hd + 0.05), y + c * (hd + 0.05)
    if gen.has_mesh("office_chair"):
        items += _mesh(gen, cx, cy, yaw + math.pi + float(gen.rng.uniform(-0.5, 0.5)), "office_chair", "chair")
    else:
        items.append(_part(cx, cy, yaw, 0, 0, 0.23, 0.22, 0.22, 0.23, "chair", gen.fabric(), collide=True))
    return items


def _cabinet(gen, out, x, y, yaw):
    hw, hd = 0.4, 0.25
    if out is None:
        return hw, hd
    return [_part(x, y, yaw, 0, 0, 0.6, hw, hd, 0.6, "cabinet", gen.metal(), collide=True)]


def _barrier(gen, out, x, y, yaw):
    if not gen.has_mesh("barrier"):
        return _crate(gen, out, x, y, yaw)
    hw, hd = assets.mesh_footprint("barrier")
    if out is None:
        return hw, hd
    return _mesh(gen, x, y, yaw, "barrier", "barrier")


_BUILDERS = {
    "bed": _bed,
    "sofa": _sofa,
    "wardrobe": _wardrobe,
    "shelf": _shelf,
    "counter": _counter,
    "table": _table,
    "dining": _dining,
    "round_table": _round_table,
    "column": _column,
    "booth": _booth,
    "crate": _crate,
    "plant": _plant,
    "clutter": _clutter,
    "desk": _desk,
    "cabinet": _cabinet,
    "barrier": _barrier,
}
_FREE_YAW = {"crate", "plant", "clutter", "round_table", "table"}

# (style, room label) -> ((builder, probability of standing against a wall), ...)
_CATALOGUE: dict[tuple[str, str], tuple[tuple[str, float], ...]] = {
    ("apartment", "living"): (("sofa", 1.0), ("shelf", 1.0), ("table", 0.0), ("plant", 0.3), ("clutter", 0.2), ("dining", 0.0), ("crate", 0.3)),
    ("apartment", "bedroom"): (("bed", 1.0), ("wardrobe", 1.0), ("shelf", 1.0), ("plant", 0.5), ("crate", 0.3), ("clutter", 0.2)),
    ("apartment", "kitchen"): (("counter", 1.0), ("counter", 1.0), ("dining", 0.0), ("plant", 0.5), ("clutter", 0.3), ("crate", 0.5)),
    ("apartment", "bathroom"): (("cabinet", 1.0), ("clutter", 0.5), ("crate", 0.5)),
    ("apartment", "study"): (("table", 1.0), ("shelf", 1.0), ("crate", 0.3), ("clutter", 0.3), ("plant", 0.5)),
    ("apartment", "*"): (("shelf", 1.0), ("crate", 0.3), ("clutter", 0.3), ("plant", 0.5)),
    ("office", "office"): (("desk", 1.0), ("desk", 0.0), ("cabinet", 1.0), ("shelf", 1.0), ("plant", 0.6), ("crate", 0.4)),
    ("office", "meeting"): (("dining", 0.0), ("dining", 0.0), ("desk", 1.0), ("plant", 0.6), ("cabinet", 1.0), ("barrier", 0.0)),
    ("office", "corridor"): (("plant", 1.0), ("cabinet", 1.0), ("barrier", 1.0)),
    ("office", "*"): (("desk", 1.0), ("cabinet", 1.0), ("plant", 0.5)),
    ("cafe", "hall"): (("round_table", 0.0), ("round_table", 0.0), ("round_table", 0.0), ("column", 0.0), ("counter", 0.5), ("plant", 0.4), ("sofa", 1.0), ("booth", 0.0)),
    ("cafe", "kitchen"): (("counter", 1.0), ("counter", 1.0), ("shelf", 1.0), ("crate", 0.5), ("cabinet", 1.0)),
    ("cafe", "storage"): (("shelf", 1.0), ("crate", 0.3), ("crate", 0.0), ("clutter", 0.3), ("barrier", 0.5)),
    ("cafe", "restroom"): (("cabinet", 1.0), ("plant", 0.5), ("crate", 0.5)),
    ("cafe", "*"): (("shelf", 1.0), ("crate", 0.4), ("plant", 0.5)),
}
