"""The simulated world: procedural scenes (``scenes``) and the MuJoCo simulator (``world``).

``from stereonav.sim import World, get_scene`` works; ``World`` (and MuJoCo) are imported lazily
so that listing scenes stays cheap.
"""

from stereonav.sim.scenes import SCENE_NAMES, STYLES, SceneSpec, get_scene, list_scenes, scenes_for_split

__all__ = ["SCENE_NAMES", "STYLES", "SceneSpec", "World", "get_scene", "list_scenes", "scenes_for_split"]


def __getattr__(name: str):
    if name == "World":
        from stereonav.sim.world import World

        return World
    raise AttributeError(f"module 'stereonav.sim' has no attribute {name!r}")
