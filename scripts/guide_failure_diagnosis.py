"""Why a waypoint-guided SNN agent fails (docs/models.md, "The lift SNN in new scenes"): per validation
episode, the steps its guide had no A* path (the waypoint then falls back to the straight line to
the goal), whether it still had none when the episode ended, and, for a failure, how many of the
true obstacle cells near where the robot stopped were on the guide's map. At each replan that finds
no path it also asks what closes the way: the start or the goal cannot be moved onto free space, or
the free space is cut, and whether A* finds a path again on the same map without its phantom cells
(those farther than ``PHANTOM`` from every true obstacle).

    python scripts/guide_failure_diagnosis.py CHECKPOINT [--scenes S ...] [--episodes N]
        [--map-option KEY=VALUE ...] [--out FILE.jsonl]

``--scenes val`` or ``val-novel-look`` takes a validation scene set (``stereonav eval --scenes``).

One JSON line per episode on stdout (and in ``--out``), then a summary line.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
from scipy.ndimage import distance_transform_edt

from stereonav.cli.options import key_value
from stereonav.constants import GOAL
from stereonav.envs import PointNavEnv
from stereonav.envs.episodes import VALIDATION_SCENE_SETS, validation_episodes_for_scene, validation_scenes
from stereonav.geometry.fusion import world_to_robot3
from stereonav.geometry.robot import RobotSpec
from stereonav.navigation import planner as P
from stereonav.navigation.geodesic import inflate
from stereonav.navigation.occupancy import OccupancyMap
from stereonav.pipeline.agents import make_agent

NEAR = 0.1
"""Metres beyond the robot's radius within which a true obstacle cell counts as the one hit."""
PHANTOM = 0.1
"""Metres: a guide-map cell farther than this from every true obstacle is a phantom (a voxel's side)."""


def _world_to_odometry(points: np.ndarray, start: np.ndarray) -> np.ndarray:
    """(N, 2) world points → the odometry frame of the episode's start pose (the guide's map frame)."""
    flat = np.concatenate([points, np.zeros((len(points), 1))], axis=1)
    return world_to_robot3(flat, start)[:, :2]


def _odometry_to_world(points: np.ndarray, start: np.ndarray) -> np.ndarray:
    """(N, 2) points of the guide's map (the odometry frame of the episode's start) → the world frame."""
    return P.robot_to_map(start, points)


def why_no_path(guide, pose: np.ndarray, goal: np.ndarray, start: np.ndarray, world: OccupancyMap,
                to_obstacle: np.ndarray) -> str:
    """What closes the way of a replan without a path: ``start`` / ``goal`` (cannot be snapped onto
    free space), ``phantoms`` (the map without its phantom cells has a path) or ``true obstacles``."""
    cfg = guide.config
    plan_map = guide._plan_map(guide.map.occupancy_map(cfg.miss_weight), pose, goal)
    blocked = inflate(plan_map, cfg.robot.radius + min(cfg.plan_margins))
    if P.snap_to_free(blocked, pose[:2], cfg.snap_distance) is None:
        return "start"
    if P.snap_to_free(blocked, goal, cfg.snap_distance) is None:
        return "goal"
    rc = np.argwhere(plan_map.grid)
    cells = world.world_to_cell(_odometry_to_world(plan_map.cell_to_world(rc), start))
    inside = world.in_bounds(cells)
    distance = np.full(len(rc), np.inf)
    distance[inside] = to_obstacle[cells[inside, 0], cells[inside, 1]]
    real = plan_map.grid.copy()
    real[tuple(rc[distance > PHANTOM].T)] = False
    path = P.plan_on_map(OccupancyMap(real, plan_map.origin, plan_map.resolution), pose[:2], goal,
                         cfg.robot.radius, cfg.plan_margins, cfg.snap_distance)
    return "phantoms" if path is not None else "true obstacles"


def diagnose(agent, env: PointNavEnv, episode) -> dict:
    obs, info = env.reset(options={"episode": episode})
    agent.reset(info)
    start = np.asarray(info["pose"], dtype=np.float64)
    world = env.occupancy_map
    to_obstacle = distance_transform_edt(~world.grid) * world.resolution  # metres to the nearest true obstacle
    guide = agent._guide
    steps, without_path, ended_without_path = 0, 0, False
    closed_by: dict[str, int] = {}
    while True:
        goal_obs = obs[GOAL]
        action = agent.act(obs, info)
        ended_without_path = guide.path is None
        without_path += ended_without_path
        if ended_without_path and guide._since_plan == 0:  # this step's replan found none
            pose = guide.odometry.pose
            why = why_no_path(guide, pose, P.goal_to_map(pose, goal_obs), start, world, to_obstacle)
            closed_by[why] = closed_by.get(why, 0) + 1
        steps += 1
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    record = {"scene": episode.scene, "episode_id": episode.episode_id, "success": bool(info["success"]),
              "steps": steps, "collided": bool(info.get("collisions", 0)), "steps_without_path": without_path,
              "ended_without_path": bool(ended_without_path and not info["success"]),
              "replans_without_path_closed_by": closed_by}
    if not info["success"]:
        centres = world.cell_to_world(np.argwhere(world.grid))  # (N, 2) centres of the true obstacle cells
        pose = np.asarray(info["pose"], dtype=np.float64)
        near = centres[np.hypot(*(centres - pose[:2]).T) < RobotSpec().radius + NEAR]
        mapped = guide.map.occupancy_map(guide.config.miss_weight)
        on_map = int((~mapped.is_free(_world_to_odometry(near, start))).sum()) if len(near) else 0
        record.update(true_cells_near_end=int(len(near)), of_them_on_guide_map=on_map)
    return record


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint")
    ap.add_argument("--scenes", nargs="+",
                    default=["procedural:apartment:9101", "procedural:office:9110", "procedural:cafe:9121"])
    ap.add_argument("--episodes", type=int, default=4, help="validation episodes per scene")
    ap.add_argument("--map-option", type=key_value, action="append", default=[], metavar="KEY=VALUE",
                    help="the guide's map settings, as stereonav eval --map-option")
    ap.add_argument("--out", default=None, help="also write the JSON lines here")
    args = ap.parse_args()
    agent = make_agent("snn", args.checkpoint, map_options=dict(args.map_option) or None)
    if agent._guide is None:
        raise SystemExit(f"{args.checkpoint} is not waypoint-guided: there is no guide to diagnose")
    records = []
    scenes = [name for s in args.scenes for name in (validation_scenes(s) if s in VALIDATION_SCENE_SETS else [s])]
    for scene in scenes:
        env = PointNavEnv(scene, resolution=agent.camera.resolution, max_steps=500)
        try:
            for episode in validation_episodes_for_scene(scene, args.episodes):
                records.append(diagnose(agent, env, episode))
                print(json.dumps(records[-1]), flush=True)
        finally:
            env.close()
    failed = [r for r in records if not r["success"]]
    summary = {"episodes": len(records), "successes": len(records) - len(failed),
               "failures_ended_without_path": sum(r["ended_without_path"] for r in failed),
               "true_cells_near_end": sum(r["true_cells_near_end"] for r in failed),
               "of_them_on_guide_map": sum(r["of_them_on_guide_map"] for r in failed),
               "replans_without_path_closed_by": {
                   why: sum(r["replans_without_path_closed_by"].get(why, 0) for r in records)
                   for why in ("start", "goal", "phantoms", "true obstacles")}}
    print(json.dumps(summary))
    if args.out:
        with open(args.out, "w") as f:
            f.writelines(json.dumps(r) + "\n" for r in [*records, summary])


if __name__ == "__main__":
    main()
