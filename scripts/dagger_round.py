"""One DAgger round, as an experiment (docs/results.md, "Why even the ground-truth grid fails").

The trained ``gt-grid`` policy drives the seen scenes from new demonstration starts (indices
1000+), the privileged expert labels every visited state, and the frames are written with the
expert's action as a new dataset directory OUT that also links every episode of BASE::

    python scripts/dagger_round.py CKPT BASE OUT EPISODES_PER_SCENE
    stereonav train --method gt-grid --data OUT --preset cpu --out RUN

Not a supported command (no resume, no workers, gt-grid only): it is the script that produced the
DAgger numbers in docs/results.md. A `stereonav collect --dagger` built on the collection
workers is the way to make it one.
"""
import os, sys, json, shutil
from pathlib import Path
import numpy as np, torch
torch.set_num_threads(1)
from stereonav.envs import PointNavEnv
from stereonav.evaluation.agents import make_agent
from stereonav.expert import ExpertAgent
from stereonav.datasets.collect import sample_demo_episode, eval_starts_goals
from stereonav.datasets.writer import EpisodeWriter
from stereonav.geometry.grid import GridSpec, voxelize_depth
from stereonav.sim.scenes import scenes_for_split
from stereonav import constants as K

ckpt, base, out = sys.argv[1], Path(sys.argv[2]), Path(sys.argv[3])
per_scene = int(sys.argv[4])
(out / "episodes").mkdir(parents=True, exist_ok=True)
for f in (base / "episodes").iterdir():
    dst = out / "episodes" / f.name
    if not dst.exists():
        os.symlink(f.resolve(), dst)
shutil.copy(base / "meta.json", out / "meta.json")
agent = make_agent("gt-grid", ckpt)
grid = GridSpec(n=64)
frames = 0; outcomes = []
for scene in scenes_for_split("seen"):
    env = PointNavEnv(scene=scene, resolution=(336, 188), with_depth=True, with_voxels=True)
    occ = env.occupancy_map; esg = eval_starts_goals(scene)
    for i in range(per_scene):
        index = 1000 + i
        ep = sample_demo_episode(scene, occ, 0, index, 0, esg)
        obs, info = env.reset(options={"episode": ep})
        info = dict(info, occupancy_map=occ)
        expert = ExpertAgent()
        try:
            expert.reset(info)
        except Exception as exc:
            print("skip", scene, index, exc); continue
        agent.reset(info)
        with EpisodeWriter(out, scene, index, env.camera, grid) as w:
            while True:
                label = env.robot.clip_action(expert.act(obs, info)).astype(np.float32)
                act = env.robot.clip_action(agent.act(obs, info)).astype(np.float32)
                w.add_frame(left=obs[K.LEFT], right=obs[K.RIGHT], depth=obs[K.DEPTH], voxels=obs[K.VOXELS],
                            goal=obs[K.GOAL], action=label, pose=info["pose"])
                obs, _, term, trunc, info = env.step(act)
                info = dict(info, occupancy_map=occ)
                if term or trunc:
                    break
            frames += len(w)
            outcomes.append(bool(info["success"]))
            w.commit(start=ep.start, goal_xy=ep.goal, geodesic_distance=ep.geodesic_distance, light_seed=ep.light_seed,
                     success=bool(info["success"]), path_length=info["path_length"], collisions=info["collisions"],
                     extra_attrs={"dagger_round": 1})
    env.close()
    print(scene, "frames so far", frames, "policy SR in rollouts %.2f" % np.mean(outcomes), flush=True)
