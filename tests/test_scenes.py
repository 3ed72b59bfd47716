"""The procedural scenes: names, splits, determinism, errors, and that they need planning."""

from __future__ import annotations

import numpy as np
import pytest

from stereonav.errors import StereoNavError, UnknownSceneError
from stereonav.sim import assets, scenes
from stereonav.sim.raster import Footprint, free_components, inflate, rasterize


def test_thirteen_scenes_five_seen_eight_novel():
    assert len(scenes.SCENE_NAMES) == 13
    assert len(scenes.scenes_for_split("seen")) == 5
    assert len(scenes.scenes_for_split("novel")) == 8
    assert scenes.scenes_for_split("all") == list(scenes.SCENE_NAMES)
    specs = scenes.list_scenes()
    assert [s.name for s in specs] == list(scenes.SCENE_NAMES)
    assert {s.split for s in specs if s.name in scenes.scenes_for_split("seen")} == {"seen"}
    novel_styles = {s.style for s in specs if s.split == "novel"}
    assert {"office", "cafe"} <= novel_styles
    assert sum(s.style != "apartment" for s in specs if s.split == "novel") >= 2
    assert all(s.style == "apartment" for s in specs if s.split == "seen")


def test_specs_are_deterministic():
    a = scenes.get_scene("apartment_2")
    b = scenes._generate.__wrapped__("apartment_2", "seen", "apartment", a.seed, "seen")  # bypass the cache
    assert a == b
    assert scenes.get_scene("apartment_2") is a  # cached


def test_unknown_scene_lists_names_and_styles():
    with pytest.raises(UnknownSceneError) as exc:
        scenes.get_scene("kitchen_99")
    msg = str(exc.value)
    assert "kitchen_99" in msg and "apartment_0" in msg and "cafe_1" in msg and "office" in msg
    for bad in ("procedural:castle:3", "procedural:office:abc", "procedural:office", "procedural:office:-5"):
        with pytest.raises(UnknownSceneError, match="apartment_0"):
            scenes.get_scene(bad)
    with pytest.raises(UnknownSceneError):
        scenes.scenes_for_split("train")


def test_procedural_names():
    s = scenes.get_scene("procedural:office:1234")
    assert s.style == "office" and s.seed == 1234 and s.split == "procedural"
    assert s.rooms >= 3
    assert scenes.get_scene("procedural:cafe:7:seen").textures_used  # restricted asset pool
    assert scenes.get_scene("procedural:apartment:5") != scenes.get_scene("procedural:apartment:6")


def test_sizes_rooms_doors_ceiling():
    for s in scenes.list_scenes():
        w, h = s.size
        assert 6.0 <= w <= 10.0 and 6.0 <= h <= 10.0, s.name
        assert s.rooms >= 3 and len(s.doors) >= s.rooms - 1, s.name
        assert all(0.8 <= d.width <= 1.0 for d in s.doors), s.name
        assert abs(s.ceiling_height - 2.6) < 0.2
        assert any(it.kind == "mesh" for it in s.items), f"{s.name} has no miniworld mesh"
        assert any(m.texture for m in s.materials), f"{s.name} has no photo texture"


def test_seen_and_novel_assets_are_disjoint():
    seen_tex, novel_tex, seen_mesh, novel_mesh = set(), set(), set(), set()
    for s in scenes.list_scenes():
        (seen_tex if s.split == "seen" else novel_tex).update(t for t in s.textures_used if not t.startswith("mesh:"))
        (seen_mesh if s.split == "seen" else novel_mesh).update(s.meshes_used)
    assert seen_tex and novel_tex and seen_mesh and novel_mesh
    assert not seen_tex & novel_tex
    assert not seen_mesh & novel_mesh
    assert set(assets.MESH_SPLIT["seen"]).isdisjoint(assets.MESH_SPLIT["novel"])


def _assert_free_space_is_one_region(s) -> None:
    grid, _ = s.occupancy(0.05)
    blocked = inflate(grid, 0.18 + 0.05, 0.05)
    _, n = free_components(blocked)
    assert n == 1
    assert (~blocked).mean() > 0.2  # plenty of room to drive


def _assert_doorways_are_clear(s) -> None:
    """A robot-sized disc fits through the middle of every doorway."""
    grid, origin = s.occupancy(0.05)
    blocked = inflate(grid, 0.18, 0.05)
    for d in s.doors:
        x, y = d.xy
        r, c = int((y - origin[1]) / 0.05), int((x - origin[0]) / 0.05)
        assert not blocked[r, c], f"{s.name}: doorway at {d.xy} blocked"


@pytest.mark.parametrize("name", list(scenes.SCENE_NAMES))
def test_free_space_is_one_region_after_inflation(name):
    _assert_free_space_is_one_region(scenes.get_scene(name))


@pytest.mark.parametrize("seed", [9003, 9211])
def test_a_shallow_office_floor_narrows_its_corridor_and_stays_drivable(seed):
    """These seeds draw a building too shallow for two 2.4 m rows of offices beside a 1.4–1.7 m
    corridor (their generation used to fail inside numpy); the corridor gives way instead."""
    s = scenes.get_scene(f"procedural:office:{seed}")
    assert s.style == "office" and s.rooms >= 3
    _assert_free_space_is_one_region(s)
    _assert_doorways_are_clear(s)


def test_doorways_are_clear():
    for s in scenes.list_scenes():
        _assert_doorways_are_clear(s)


def test_rasterize_hand_cases():
    bounds = (0.0, 1.0, 0.0, 1.0)
    box = Footprint("box", 0.5, 0.5, 0.1, 0.2, 0.0, 0.0, 1.0)
    grid, origin = rasterize([box], bounds, 0.1)
    assert origin == (0.0, 0.0) and grid.shape == (10, 10)
    # x in [0.4, 0.6] → cols 4, 5 (grown by half a cell, the neighbouring centres 0.35/0.65 count too)
    assert grid[5, 5] and grid[3, 5] and grid[6, 4]
    assert not grid[5, 8] and not grid[0, 0]
    high = Footprint("box", 0.5, 0.5, 0.1, 0.1, 0.0, 1.0, 2.0)  # above the robot: not an obstacle
    assert not rasterize([high], bounds, 0.1)[0].any()
    cyl = Footprint("cylinder", 0.25, 0.75, 0.1, 0.1, 0.0, 0.0, 0.5)
    g = rasterize([cyl], bounds, 0.05)[0]
    assert g[15, 5] and not g[15, 10]
    assert np.array_equal(inflate(np.zeros((3, 3), bool), 0.5, 0.1), np.zeros((3, 3), bool))


# -- randomised-appearance training scenes -------------------------------------------------------
def _novel_assets() -> tuple[set[str], set[str]]:
    tex = {t for role in assets.TEXTURES["novel"].values() for t in role} | set(assets.portraits("novel"))
    return tex, set(assets.MESH_SPLIT["novel"])


def test_randomised_scenes_never_use_a_novel_texture_or_mesh():
    novel_tex, novel_mesh = _novel_assets()
    procedural = 0
    for k in range(8):
        s = scenes.get_scene(f"proc_dr_{k}")
        assert s.split == scenes.EXTRA_SPLIT and s.style == "apartment"
        used = {t for t in s.textures_used if not t.startswith("mesh:")}
        assert not used & novel_tex, s.name
        assert not set(s.meshes_used) & novel_mesh, s.name
        procedural += sum(t.startswith(assets.BUILTIN_PREFIX) for t in used)
    assert procedural > 0  # the random pool's own textures are drawn
    assert not set(assets.SPARE_TEXTURES) & novel_tex
    assert not set(assets.SPARE_TEXTURES) & {t for role in assets.TEXTURES["seen"].values() for t in role}


def test_randomised_scenes_are_deterministic_named_and_leave_other_pools_alone():
    from stereonav.pipeline.collect import resolve_scenes

    a = scenes.get_scene("proc_dr_3")
    assert a == scenes._generate.__wrapped__("proc_dr_3", scenes.EXTRA_SPLIT, "apartment", scenes.DR_SEED_BASE + 3,
                                             assets.RANDOM_POOL)
    assert a != scenes.get_scene("proc_dr_4")
    assert resolve_scenes(["dr:2", "extra:1"]) == ["proc_dr_0", "proc_dr_1", "proc_apartment_0"]
    with pytest.raises(StereoNavError, match="dr:N"):
        resolve_scenes(["dr:x"])
    for bad in ("proc_dr_01", "proc_dr_10000", "procedural:office:3:fancy"):
        with pytest.raises(UnknownSceneError):
            scenes.get_scene(bad)
    s = scenes.get_scene("procedural:office:9110:random")
    assert s.style == "office" and any(t.startswith(assets.BUILTIN_PREFIX) for t in s.textures_used)
    # a seen-pool scene draws no procedural texture
    seen = scenes.get_scene("apartment_0")
    assert not any(t.startswith(assets.BUILTIN_PREFIX) for t in seen.textures_used)


def test_procedural_texture_names_round_trip_and_bad_ones_are_refused():
    tex = assets.BuiltinTexture("checker", (0.1, 0.2, 0.3), (0.9, 0.8, 0.7), "random", 0.25)
    assert tex.name() == "builtin:checker:0.10,0.20,0.30:0.90,0.80,0.70:random:0.250"
    assert assets.parse_builtin_texture(tex.name()) == tex
    rng = np.random.default_rng(0)
    for _ in range(20):
        name = assets.random_builtin_texture(rng)
        assert assets.parse_builtin_texture(name).name() == name
    for bad in ("builtin:stripes:0,0,0:1,1,1:none:0", "builtin:flat:0,0:1,1,1:none:0", "builtin:flat:0,0,0:1,1,1:none:2",
                "builtin:flat", "wood_1"):
        with pytest.raises(StereoNavError, match="malformed procedural texture"):
            assets.parse_builtin_texture(bad)


def test_a_randomised_scene_compiles_with_its_procedural_textures():
    import mujoco

    from stereonav.sim.builder import compile_scene

    s = scenes.get_scene("proc_dr_0")
    built = compile_scene(s)
    photo_or_mesh = {t for t in s.textures_used if not t.startswith(("builtin:", "portraits/"))}
    n_builtin = len({m.texture for m in s.materials if m.texture and m.texture.startswith(assets.BUILTIN_PREFIX)})
    assert n_builtin > 0
    builtin = [i for i in range(built.model.ntex) if mujoco.mj_id2name(built.model, mujoco.mjtObj.mjOBJ_TEXTURE, i).count("_") == 0]
    assert len(builtin) >= n_builtin and photo_or_mesh


def test_novel_look_validation_set_is_the_validation_layouts_in_novel_assets_only():
    from stereonav.envs.episodes import VALIDATION_PROCEDURAL, validation_scenes

    novel_tex, novel_mesh = _novel_assets()
    names = validation_scenes("val-novel-look")
    assert names == [f"{n}:novel" for n in VALIDATION_PROCEDURAL]
    for name, mixed in zip(names, VALIDATION_PROCEDURAL):
        s, m = scenes.get_scene(name), scenes.get_scene(mixed)
        assert s.style == m.style and s.split != "seen"
        used = {t for t in s.textures_used if not t.startswith("mesh:")}
        assert used and used <= novel_tex, name
        assert set(s.meshes_used) <= novel_mesh, name
    assert validation_scenes("val")[-6:] == list(VALIDATION_PROCEDURAL)
    second = validation_scenes("val-novel-look-2")
    assert len(second) == 6 and not set(second) & set(names)
    taken = {scenes.get_scene(n).seed for n in [*scenes.SCENE_NAMES, *names]}
    for name in second:  # the same look on other layouts
        s = scenes.get_scene(name)
        assert {t for t in s.textures_used if not t.startswith("mesh:")} <= novel_tex and set(s.meshes_used) <= novel_mesh
        assert s.seed not in taken
    with pytest.raises(ValueError, match="unknown validation scene set 'val-novel'"):
        validation_scenes("val-novel")
