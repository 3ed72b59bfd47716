"""The photo textures and textured meshes that the ``miniworld`` package ships (Apache-2.0).

The files are found on disk without importing ``miniworld`` (its ``__init__`` imports pyglet,
which needs a display). The lists are partitioned between the ``seen`` scenes (the only ones
demonstrations come from) and the ``novel`` ones, so that a policy evaluated on novel scenes has
never seen their wall, floor and furniture textures nor their object meshes.
"""

from __future__ import annotations

import functools
import importlib.util
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from stereonav.errors import StereoNavError


@functools.lru_cache(maxsize=1)
def miniworld_dir() -> Path:
    """Directory of the installed ``miniworld`` package (holds ``textures/`` and ``meshes/``)."""
    spec = importlib.util.find_spec("miniworld")
    if spec is None or not spec.submodule_search_locations:
        raise StereoNavError("the 'miniworld' package is not installed (pip install miniworld): its textures and meshes build the scenes")
    return Path(list(spec.submodule_search_locations)[0])


def texture_path(name: str) -> Path:
    """Path of a miniworld texture, e.g. ``"brick_wall_1"`` or ``"portraits/alessandro_allori1"``."""
    path = miniworld_dir() / "textures" / f"{name}.png"
    if not path.is_file():
        raise StereoNavError(f"miniworld texture {name!r} not found at {path}")
    return path


def mesh_path(name: str) -> Path:
    path = miniworld_dir() / "meshes" / f"{name}.obj"
    if not path.is_file():
        raise StereoNavError(f"miniworld mesh {name!r} not found at {path}")
    return path


# Texture palettes by role. Each role's list is split between the seen and the novel scenes.
TEXTURES: dict[str, dict[str, tuple[str, ...]]] = {
    "seen": {
        "wall": ("drywall_1", "stucco_1", "brick_wall_1", "concrete_1"),
        "floor": ("wood_planks_1", "floor_tiles_bw_1", "marble_1"),
        "ceiling": ("ceiling_tiles_1",),
        "furniture": ("wood_1", "cardboard_1", "cardboard_2", "metal_grill_1", "concrete_2"),
    },
    "novel": {
        "wall": ("cinder_blocks_1", "concrete_3", "concrete_4", "white_1"),
        "floor": ("concrete_tiles_1", "floor_tiles_white", "marble_2", "wood_2"),
        "ceiling": ("ceiling_tile_noborder_1",),
        "furniture": ("wood_2", "cardboard_3", "cardboard_4", "metal_grill_2", "rock_1"),
    },
}


RANDOM_POOL = "random"
"""The domain-randomised asset pool of training scenes (``proc_dr_K``, ``procedural:STYLE:SEED:random``):
the seen photo textures and :data:`SPARE_TEXTURES` under random tints, plus MuJoCo's procedural
textures (:func:`random_builtin_texture`), and the seen meshes; never a novel texture or mesh."""

SPARE_TEXTURES: tuple[str, ...] = (
    "asphalt_1", "grass_1", "grass_2", "lava_1", "lava_2", "slime_1", "water_1", "water_2", "water_3",
    "airduct_grate_1", "door_doom_1", "door_doom_2", "door_garage_red", "door_garage_white",
)
"""miniworld photo textures in neither the seen nor the novel pool (only randomised scenes use
them). The spare ones that are not square (a fence, three steel doors) are left out: MuJoCo maps
a file onto a cube only when it is."""

BUILTIN_PREFIX = "builtin:"
BUILTIN_KINDS = ("checker", "gradient", "flat")
BUILTIN_MARKS = ("none", "edge", "cross", "random")


@dataclass(frozen=True)
class BuiltinTexture:
    """A MuJoCo procedural texture (``<texture builtin=...>``), named in a scene as
    ``builtin:KIND:R,G,B:R,G,B:MARK:RANDOM`` (colours in 0..1; :func:`parse_builtin_texture`)."""

    kind: str
    rgb1: tuple[float, float, float]
    rgb2: tuple[float, float, float]
    mark: str = "none"
    random: float = 0.0
    """Fraction of pixels set to the mark colour (``mark="random"``): speckle for stereo to match."""

    def name(self) -> str:
        c = lambda rgb: ",".join(f"{v:.2f}" for v in rgb)  # noqa: E731
        return f"{BUILTIN_PREFIX}{self.kind}:{c(self.rgb1)}:{c(self.rgb2)}:{self.mark}:{self.random:.3f}"


def parse_builtin_texture(name: str) -> BuiltinTexture:
    """The inverse of :meth:`BuiltinTexture.name`; a malformed name raises :class:`StereoNavError`."""
    parts = name[len(BUILTIN_PREFIX):].split(":") if name.startswith(BUILTIN_PREFIX) else []
    try:
        kind, rgb1, rgb2, mark, random = parts
        colours = [tuple(float(v) for v in rgb.split(",")) for rgb in (rgb1, rgb2)]
        frac = float(random)
    except ValueError:
        raise StereoNavError(f"malformed procedural texture {name!r} (expected builtin:KIND:R,G,B:R,G,B:MARK:RANDOM)") from None
    if kind not in BUILTIN_KINDS or mark not in BUILTIN_MARKS or any(len(c) != 3 for c in colours) or not 0.0 <= frac <= 1.0:
        raise StereoNavError(f"malformed procedural texture {name!r}: kind in {BUILTIN_KINDS}, mark in {BUILTIN_MARKS}, "
                             "three colour values each, random in 0..1")
    return BuiltinTexture(kind, colours[0], colours[1], mark, frac)  # type: ignore[arg-type]


def random_builtin_texture(rng: np.random.Generator) -> str:
    """A random procedural texture's name: checkers, gradients and flat colours, half of them
    speckled. Flat unspeckled ones are the textureless surfaces stereo matching cannot lock on."""
    kind = BUILTIN_KINDS[int(rng.integers(len(BUILTIN_KINDS)))]
    rgb1 = tuple(float(v) for v in rng.uniform(0.05, 1.0, 3))
    rgb2 = tuple(float(v) for v in rng.uniform(0.05, 1.0, 3))
    speckle = bool(rng.random() < 0.5)
    tex = BuiltinTexture(kind, rgb1, rgb2, "random" if speckle else "none",  # type: ignore[arg-type]
                         float(rng.uniform(0.02, 0.3)) if speckle else 0.0)
    return tex.name()


@dataclass(frozen=True)
class MeshAsset:
    """A miniworld mesh and the real-world height it is scaled to (the OBJ files mix units)."""

    name: str
    height: float
    """Target height, metres."""
    texture: str | None
    """``meshes/<texture>.png`` for textured meshes, None for plain-coloured ones."""
    rgba: tuple[float, float, float, float] = (0.8, 0.8, 0.8, 1.0)


MESHES: dict[str, MeshAsset] = {
    m.name: m
    for m in (
        MeshAsset("barrel", 0.9, "barrel"),
        MeshAsset("cone", 0.5, "cone"),
        MeshAsset("duckie", 0.45, "duckie"),
        MeshAsset("medkit", 0.3, "medkit"),
        MeshAsset("tree", 1.5, None, (0.25, 0.5, 0.15, 1.0)),
        MeshAsset("ball", 0.4, None, (0.85, 0.2, 0.15, 1.0)),
        MeshAsset("office_chair", 0.95, "office_chair"),
        MeshAsset("office_desk", 0.76, "office_desk"),
        MeshAsset("barrier", 0.9, "barrier"),
        MeshAsset("potion", 0.5, "potion"),
        MeshAsset("tree_pine", 1.6, None, (0.15, 0.4, 0.2, 1.0)),
    )
}

MESH_SPLIT: dict[str, tuple[str, ...]] = {
    "seen": ("barrel", "cone", "duckie", "medkit", "tree", "ball"),
    "novel": ("office_chair", "office_desk", "barrier", "potion", "tree_pine"),
}


def portraits(split: str) -> tuple[str, ...]:
    """Painting textures (``textures/portraits``): even-indexed ones for seen (and randomised) scenes,
    odd for novel."""
    files = sorted((miniworld_dir() / "textures" / "portraits").glob("*.png"))
    names = tuple(f"portraits/{f.stem}" for f in files)
    return names[0::2] if split in ("seen", RANDOM_POOL) else names[1::2]


@functools.cache
def mesh_extent(name: str) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box (min, max) of an OBJ's vertices in its own units, axes converted to z-up.

    miniworld's OBJ files are y-up; the scene builder rotates them +90° about x, which maps
    (x, y, z) to (x, -z, y).
    """
    verts = []
    with open(mesh_path(name)) as f:
        for line in f:
            if line.startswith("v "):
                verts.append([float(t) for t in line.split()[1:4]])
    v = np.asarray(verts)  # (N, 3) y-up
    v = np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1)  # (N, 3) z-up
    return v.min(axis=0), v.max(axis=0)


def mesh_scale(name: str) -> float:
    """Uniform scale that gives the mesh its real-world height."""
    lo, hi = mesh_extent(name)
    return MESHES[name].height / float(hi[2] - lo[2])


def mesh_footprint(name: str) -> tuple[float, float]:
    """Half sizes (x, y) in metres of the scaled mesh's footprint (before the item's yaw)."""
    lo, hi = mesh_extent(name)
    s = mesh_scale(name)
    return (float(hi[0] - lo[0]) * s / 2.0, float(hi[1] - lo[1]) * s / 2.0)
