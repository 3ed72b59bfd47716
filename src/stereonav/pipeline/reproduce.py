"""``stereonav reproduce``: collect → train every method → evaluate → report, every stage resumable.

Layout of ``OUT``::

    data/                     the demonstrations (seen scenes only)
    train/<run>/              one training run per method / ablation (model.pt when finished)
    eval/<run>/episodes.jsonl one evaluation per run, on the seen and novel scenes' fixed episodes
    eval/<run>/summary.json   its SR / SPL / NE, as stereonav eval writes it
    cost.json                 the computation-cost table (stereonav bench --models)
    report/                   tables (Markdown, LaTeX), figures, summary.json
    reproduce.json            the resolved preset and which stages are done

Re-running the same command continues where it stopped: finished stages are skipped (a stage is
finished when its output exists: ``model.pt``, a complete ``episodes.jsonl``, ...), unfinished ones
resume from their own checkpoints.
"""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any

from stereonav.atomic import write_json, write_text
from stereonav.methods import RunSpec, method_names, reproduction_runs

Run = RunSpec
"""One trained (or, for the planner, evaluated-only) agent of the reproduction."""



def seeded_methods() -> tuple[str, ...]:
    """The methods cheap enough to train with several seeds in a ``cpu`` reproduction (``--seeds``)."""
    return method_names(lambda m: m.seeded)


def with_seeds(runs: tuple[Run, ...], seeds, preset_seed: int) -> tuple[Run, ...]:
    """``runs`` plus, for each run of a :func:`seeded_methods` method, one copy per extra seed.

    The run itself keeps the preset's seed (its row in the main table); a seed equal to it adds
    nothing. Copies are ablation-only (``report_as`` None) and follow their run.
    """
    out: list[Run] = []
    for r in runs:
        out.append(r)
        if r.trained and r.method in seeded_methods() and r.seed_of is None:
            out += [dataclasses.replace(r, name=f"{r.name}-seed{s}", report_as=None, seed=int(s), seed_of=r.name)
                    for s in dict.fromkeys(seeds) if int(s) != preset_seed]
    return tuple(out)


def seed_table(out: Path, runs: tuple[Run, ...], preset_seed: int, finished: set[str]) -> list[dict]:
    """Per run evaluated with several seeds: SR (all / seen / novel) of each seed, their mean and spread."""
    import numpy as np

    from stereonav.envs.metrics import aggregate
    from stereonav.evaluation.runner import read_records

    groups: dict[str, list[tuple[int, list]]] = {}
    for r in runs:
        base = r.seed_of or r.name
        if f"eval:{r.name}" in finished and any(c.seed_of == base for c in runs):
            recs = read_records(out / "eval" / r.name / "episodes.jsonl")
            groups.setdefault(base, []).append((preset_seed if r.seed is None else r.seed, recs))
    rows = []
    for base, per_seed in groups.items():
        seeds: list[dict[str, Any]] = []
        row: dict[str, Any] = {"run": base, "seeds": seeds}
        for seed, recs in sorted(per_seed, key=lambda x: x[0]):
            entry: dict[str, Any] = {"seed": seed, "n": len(recs)}
            for split in ("all", "seen", "novel"):
                rs = [x for x in recs if split == "all" or x.get("split") == split]
                entry[split] = aggregate(rs)["SR"]["mean"] if rs else None
            entry["collision_ended"] = int(sum(x["collisions"] > 0 and not x["success"] for x in recs))
            seeds.append(entry)
        for split in ("all", "seen", "novel"):
            vals = [e[split] for e in seeds if e[split] is not None]
            row[split] = {"mean": float(np.mean(vals)) if vals else None,
                          "sd": float(np.std(vals, ddof=1)) if len(vals) > 1 else None}
        rows.append(row)
    return rows


def write_seed_table(rows: list[dict], report_dir: Path) -> Path | None:
    """``report/seeds.md`` (and ``seeds.json``): SR mean ± standard deviation over training seeds."""
    if not rows:
        return None
    report_dir.mkdir(parents=True, exist_ok=True)
    lines = ["# SR over training seeds (mean ± standard deviation; per seed in brackets)", "",
             "| run | SR all | SR seen | SR novel | per seed (all) | ended by a collision (per seed) |",
             "|---|---|---|---|---|---|"]

    def cell(stat):
        if stat["mean"] is None:
            return "–"
        return f"{stat['mean']:.2f}" + (f" ± {stat['sd']:.2f}" if stat["sd"] is not None else "")

    for r in rows:
        per = " / ".join(f"{e['all']:.2f} (seed {e['seed']})" for e in r["seeds"])
        coll = " / ".join(f"{e['collision_ended']}/{e['n']}" for e in r["seeds"])
        lines.append(f"| {r['run']} | {cell(r['all'])} | {cell(r['seen'])} | {cell(r['novel'])} | {per} | {coll} |")
    path = report_dir / "seeds.md"
    write_text(path, "\n".join(lines) + "\n")
    write_json(report_dir / "seeds.json", rows)
    return path


def _say(msg: str) -> None:
    print(f"[reproduce {time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


def _state(out: Path) -> dict:
    p = out / "reproduce.json"
    return json.loads(p.read_text()) if p.exists() else {"done": []}


def _mark(out: Path, state: dict, stage: str) -> None:
    # Re-read first: two ``reproduce --only`` processes may share one OUT (one per core), and
    # neither may drop the stages the other finished.
    on_disk = _state(out)
    for done in on_disk.get("done", []):
        if done not in state["done"]:
            state["done"].append(done)
    if stage not in state["done"]:
        state["done"].append(stage)
    # The preset is stored once, by the first mark: a process that started earlier (perhaps with
    # older code) must not put its own copy back over it.
    if on_disk.get("preset") is not None:
        state["preset"] = on_disk["preset"]
    write_json(out / "reproduce.json", state)


def reproduce(preset_name: str, out: Path, runs: tuple[Run, ...] | None = None, workers: int = 2,
              progress: bool = True, skip_cost: bool = False, threads: int | None = None,
              recipe: str | None = None, seeds=None, overrides=(), eval_workers: int = 1) -> dict:
    """Run (or continue) the reproduction in ``out``; returns the report's paths.

    Each run is trained and then evaluated before the next one starts, so an interrupted
    reproduction already holds complete rows. ``threads`` overrides the preset's torch threads
    (speed only, never the numbers: a resumed reproduction may change it). ``recipe`` is the policy
    recipe of every run that names none (default: :data:`~stereonav.configs.recipes.DEFAULT_RECIPE`).
    ``seeds``: also train and evaluate the :func:`seeded_methods` runs with these training seeds
    (:func:`with_seeds`); ``report/seeds.md`` gives their mean ± spread. ``overrides``: dotted
    ``SECTION.FIELD=VALUE`` changes to the preset (:func:`~stereonav.configs.presets.apply_overrides`).
    ``eval_workers``: processes each evaluation runs its episodes in (speed only, never the records;
    :mod:`~stereonav.pipeline.eval_pool`).

    The stages, each skipped when done: collect (:func:`_collect`), per run train and evaluate
    (:func:`_train_run`, :func:`_evaluate_run`), the cost table (:func:`_cost`), the report
    (:func:`_report`).
    """
    from stereonav.configs import get_preset, to_dict
    from stereonav.configs.presets import apply_overrides
    from stereonav.configs.recipes import DEFAULT_RECIPE, get_recipe

    recipe = get_recipe(recipe or DEFAULT_RECIPE).name
    preset = apply_overrides(get_preset(preset_name), overrides)
    all_runs = reproduction_runs()
    runs = all_runs if runs is None else runs
    if seeds:
        runs = with_seeds(runs, seeds, preset.train.seed)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    state = _state(out)
    resolved = json.loads(json.dumps(to_dict(preset)))  # as saved: tuples become lists
    if state.get("preset") is not None:
        from stereonav.train.run import config_differences

        diffs = config_differences({"preset": state["preset"]}, {"preset": resolved})
        if diffs:
            from stereonav.errors import StereoNavError

            raise StereoNavError(f"{out} holds a reproduction with another preset (differs in: {', '.join(diffs)}); "
                                 "use a new --out")
    state["preset"] = resolved
    if not progress:
        preset = preset.replace(train={"progress": False})
    if threads is not None:
        import torch

        preset = preset.replace(train={"num_threads": threads})
        torch.set_num_threads(threads)  # the evaluation's too, when training is done already
    trains = any(r.trained for r in runs)  # the planner alone needs no demonstrations
    stages = (["collect"] if trains else []) + [
        s for r in runs for s in ((f"train:{r.name}",) if r.trained else ()) + (f"eval:{r.name}",)
    ] + ["cost", "report"]

    def step(stage: str) -> bool:
        k = stages.index(stage) + 1
        if stage in state["done"]:
            _say(f"stage {k}/{len(stages)} {stage}: done already")
            return False
        _say(f"stage {k}/{len(stages)} {stage} ...")
        return True

    if trains and step("collect"):
        _collect(out, preset, workers, progress)
        _mark(out, state, "collect")
    for r in runs:
        if r.trained and step(f"train:{r.name}"):
            _train_run(out, r, preset, recipe)
            _mark(out, state, f"train:{r.name}")
        if step(f"eval:{r.name}"):
            _evaluate_run(out, r, preset, progress, eval_workers)
            _mark(out, state, f"eval:{r.name}")
    if skip_cost:
        _say(f"stage {stages.index('cost') + 1}/{len(stages)} cost: skipped (--skip-cost); the report has no cost table")
    elif step("cost"):
        _cost(out, preset, preset_name)
        _mark(out, state, "cost")
    # The report is cheap: always rewritten from every finished evaluation on disk, including
    # those of other ``--only`` processes sharing this OUT (unfinished ones are left out).
    _say(f"stage {len(stages)}/{len(stages)} report ...")
    finished = set(_state(out).get("done", [])) | set(state["done"])
    paths = _report(out, preset, preset_name, runs, all_runs, finished)
    _mark(out, state, "report")
    _say(f"report: {paths['report']}")
    return {k: str(v) for k, v in paths.items() if not isinstance(v, dict)}


def _collect(out: Path, preset, workers: int, progress: bool) -> None:
    """The demonstrations of the seen scenes, into ``out/data`` (resumed where it stopped)."""
    from stereonav.pipeline.collect import CollectConfig, collect
    from stereonav.sim.scenes import scenes_for_split

    data = out / "data"
    cfg = CollectConfig(
        scenes=tuple(scenes_for_split("seen")), episodes_per_scene=preset.data.episodes_per_scene,
        camera=preset.data.camera_spec(), max_steps=preset.data.max_steps,
    )
    collect(data, cfg, workers=workers, resume=(data / "meta.json").exists(), progress=progress)


def _train_run(out: Path, r: Run, preset, recipe: str) -> None:
    from stereonav.configs.recipes import apply_recipe
    from stereonav.train.run import train_method

    run_dir = out / "train" / r.name
    run_preset = apply_recipe(preset, r.method, r.recipe or recipe)
    if r.seed is not None:
        run_preset = run_preset.replace(train={"seed": r.seed})
    run_preset = _without_emulated_bf16(run_preset)
    train_method(method=r.method, data=out / "data", out=run_dir, preset=run_preset, modular=r.modular,
                 grid_n=r.grid_n, resume=(run_dir / "config.json").exists())


def _without_emulated_bf16(preset):
    """``preset`` with bf16 autocast off on a CPU-only machine that would emulate it (as ``stereonav train``)."""
    from stereonav.cpu import EMULATED_BF16, bf16_emulated_in_training

    stages = preset.train.stage_overrides
    if not (preset.train.amp or any(f.get("amp") for f in stages.values())) or not bf16_emulated_in_training():
        return preset
    _say(f"bf16 off: {EMULATED_BF16}")
    stages = {name: {**f, "amp": False} if "amp" in f else f for name, f in stages.items()}
    return preset.replace(train={"amp": False, "stage_overrides": stages})


def _evaluate_run(out: Path, r: Run, preset, progress: bool, workers: int = 1) -> None:
    """``r`` on the fixed episodes of every seen and novel scene, into ``out/eval/<run>`` (in ``workers`` processes)."""
    from stereonav.evaluation.runner import eval_camera, evaluate, resolve_scenes
    from stereonav.pipeline.agents import make_agent

    agent_args: dict[str, Any]
    if r.trained:
        agent_args = dict(method=r.method, checkpoint=str(out / "train" / r.name / "model.pt"))
    else:
        ckpt = out / "train" / r.checkpoint_from / "model.pt" if r.checkpoint_from else None
        if ckpt is not None and not ckpt.is_file():
            from stereonav.errors import StereoNavError

            raise StereoNavError(f"run {r.name} reads {ckpt}: train the {r.checkpoint_from} run first")
        agent_args = dict(method=r.method, checkpoint=None if ckpt is None else str(ckpt),
                          camera=preset.data.camera_spec(), perception=r.perception)
    agent = make_agent(**agent_args)
    name, scenes = r.report_as or r.name, resolve_scenes(["seen", "novel"])
    eval_dir = out / "eval" / r.name
    if workers > 1:
        from stereonav.pipeline.eval_pool import evaluate_pool

        records = evaluate_pool(agent_args, name, scenes, preset.eval.episodes_per_scene, eval_dir,
                                eval_camera(agent, name, agent.camera, None), workers=workers, progress=progress,
                                max_steps=preset.eval.max_steps)
    else:
        records = evaluate(lambda: agent, name, scenes, preset.eval.episodes_per_scene, eval_dir,
                           camera=agent.camera, progress=progress, max_steps=preset.eval.max_steps)
    _write_eval_summary(eval_dir, records, name, agent_args.get("checkpoint"), preset.eval.max_steps)


def _write_eval_summary(eval_dir: Path, records: list[dict], method: str, checkpoint: str | None,
                        max_steps: int) -> None:
    """``summary.json`` beside the run's ``episodes.jsonl``, as ``stereonav eval`` writes it."""
    from stereonav.envs.metrics import summarize

    summary = summarize(records)
    summary.update(method=method, checkpoint=checkpoint, episode_set="test", max_steps=max_steps,
                   collisions="end")
    write_json(eval_dir / "summary.json", summary)


def _cost(out: Path, preset, preset_name: str) -> None:
    """``out/cost.json``: ``stereonav bench --models`` with every model built as this preset trains it."""
    from stereonav.evaluation.cost import run as bench_models

    # cpu: 336×188 only, 3 repeats
    cost = bench_models(quick=preset_name != "paper", method_options=preset.model.method_options)
    write_text(out / "cost.json", json.dumps(cost, indent=1, default=float) + "\n")


def _report(out: Path, preset, preset_name: str, runs, all_runs, finished: set[str]) -> dict:
    """``out/report`` from every finished evaluation: the main table, the ablations, the seed table."""
    from stereonav.evaluation.report import write_report
    from stereonav.evaluation.runner import read_records

    def recs(name: str):
        return read_records(out / "eval" / name / "episodes.jsonl") if f"eval:{name}" in finished else []

    records = {r.report_as: recs(r.name) for r in all_runs if r.report_as}
    records = {m: rs for m, rs in records.items() if rs}
    ablations: dict[str, dict[Any, Any]] = {}
    if recs("snn-no-modular"):
        ablations["modular"] = {"with": records.get("snn", []), "without": recs("snn-no-modular")}
    if recs("gt-grid-16") or recs("gt-grid-4"):
        from stereonav.evaluation.cost import grid_size_cost

        grid_recs = {64: records.get("gt-grid", []), 16: recs("gt-grid-16"), 4: recs("gt-grid-4")}
        grid_cost = grid_size_cost(preset.data.camera_spec(), sizes=tuple(grid_recs))
        ablations["grid_size"] = {n: {"records": rs, **grid_cost[n]} for n, rs in grid_recs.items()}
    cost_path = out / "cost.json"
    cost = json.loads(cost_path.read_text()) if cost_path.exists() else None
    paths = write_report(records, out / "report", cost_table=_cost_table(cost), ablations=ablations,
                         title=f"stereonav reproduction, preset {preset_name}")
    seeded = tuple(runs) + tuple(c for c in with_seeds(all_runs, seeds_on_disk(out), preset.train.seed) if c not in runs)
    seeds_path = write_seed_table(seed_table(out, seeded, preset.train.seed, finished), out / "report")
    if seeds_path is not None:
        paths["seeds"] = seeds_path
    paths["runs"] = copy_run_records(out, finished)
    return paths


def reproduction_status(out: Path, runs: tuple[Run, ...], episodes: int) -> list[dict]:
    """Where each run of the reproduction in ``out`` stands, read from its files (nothing is run).

    Per run: ``train``, ``"done"`` once ``model.pt`` exists, else ``"<epochs done>/<epochs>"`` from
    its ``config.json`` and ``metrics.jsonl`` (None: not started; ``"–"``: evaluated only);
    ``eval``, ``"<records>/<episodes>"`` (``"done"`` when the stage is marked done); ``sr``, the
    success rate of the records so far (None without any); ``claimed``, whether a
    ``scripts/reproduce_worker.sh`` worker holds the run (``OUT/claims/RUN``).
    """
    from stereonav.evaluation.runner import read_records

    out = Path(out)
    done = set(_state(out).get("done", []))
    rows = []
    for r in runs:
        row: dict[str, Any] = {"run": r.name, "train": "–", "eval": None, "sr": None,
                               "claimed": (out / "claims" / r.name).is_dir()}
        if r.trained:
            row["train"] = _train_progress(out / "train" / r.name)
        recs = read_records(out / "eval" / r.name / "episodes.jsonl")
        if f"eval:{r.name}" in done:
            row["eval"] = "done"
        elif recs or (out / "eval" / r.name).is_dir():
            row["eval"] = f"{len(recs)}/{episodes}"
        if recs:
            row["sr"] = sum(bool(x["success"]) for x in recs) / len(recs)
        rows.append(row)
    return rows


def _train_progress(run_dir: Path) -> str | None:
    """``"done"``, ``"<epochs done>/<epochs> (<stage> <its epochs done>/<its epochs>)"`` of a training
    run directory, or None if it has not started."""
    if (run_dir / "model.pt").is_file():
        return "done"
    cfg_path = run_dir / "config.json"
    if not cfg_path.is_file():
        return None
    stages = [(st["name"], int(st.get("epochs", 0))) for st in json.loads(cfg_path.read_text()).get("stages", [])]
    from stereonav.evaluation.runner import read_records

    epochs = read_records(run_dir / "metrics.jsonl")  # one line per epoch; a torn last line is dropped
    done = int(epochs[-1].get("global_epoch", 0)) if epochs else 0
    total = sum(n for _, n in stages)
    before = 0
    for name, n in stages:  # the stage in progress: the first whose epochs are not all done
        if done < before + n:
            return f"{done}/{total} ({name} {done - before}/{n})"
        before += n
    return f"{done}/{total}"


def status_markdown(rows: list[dict]) -> str:
    """:func:`reproduction_status` as a Markdown table."""
    lines = ["| run | train (epochs) | eval (episodes) | SR so far | claimed by a worker |", "|---|---|---|---|---|"]
    for row in rows:
        sr = "–" if row["sr"] is None else f"{row['sr']:.2f}"
        lines.append(f"| {row['run']} | {row['train'] or 'not started'} | {row['eval'] or 'not started'} | {sr} | "
                     f"{'yes' if row['claimed'] else ''} |")
    return "\n".join(lines) + "\n"


RUN_RECORDS = {"train": ("config.json", "metrics.jsonl"), "eval": ("episodes.jsonl", "summary.json")}
"""The small files of each run that :func:`copy_run_records` keeps in the report, by stage folder."""


def copy_run_records(out: Path, finished: set[str]) -> Path:
    """``out/report/runs/<run>/``: every finished run's config, training curve and per-episode records.

    They are kilobytes, where the run's checkpoints and the demonstrations are hundreds of
    megabytes, so the report alone can be kept (committed, archived) and still holds what every
    table in it was computed from; a later report over other runs can read these records back.
    """
    from stereonav.atomic import atomic_write

    dest = out / "report" / "runs"
    for stage, names in RUN_RECORDS.items():
        for src_dir in sorted((out / stage).glob("*")) if (out / stage).is_dir() else ():
            if f"{stage}:{src_dir.name}" not in finished:
                continue
            for name in names:
                if (src_dir / name).is_file():
                    with atomic_write(dest / src_dir.name / name, "wb") as fh:
                        fh.write((src_dir / name).read_bytes())
    return dest


def seeds_on_disk(out: Path) -> list[int]:
    """The extra seeds whose runs exist under ``out/eval`` (``RUN-seedS``): other processes' included."""
    import re

    found = set()
    for p in (out / "eval").glob("*-seed*"):
        m = re.fullmatch(r".+-seed(\d+)", p.name)
        if m:
            found.add(int(m.group(1)))
    return sorted(found)


COST_VARIANTS = ("fp32", "opt_bf16")
"""The latency variants of ``bench --models`` that the report's cost table shows (eager fp32, and
the optimised bf16 path that ``stereonav eval`` runs)."""


def _cost_table(bench: dict | None) -> dict | None:
    """``stereonav bench --models`` results → the report's cost-table input.

    ``{"rows": [{"method", "resolution", "params_m", "macs_g", "latency": {variant: {"median_ms"}}}]}``
    becomes ``{method: {"params": int, "macs": {res: int}, "hz": {res: {variant: Hz}}}}`` plus
    ``_``-notes on the machine (threads, load average), which the report prints under the table.
    """
    if not bench or not bench.get("rows"):
        return None
    table: dict = {}
    for row in bench["rows"]:
        entry = table.setdefault(row["method"], {"params": None, "macs": {}, "hz": {}})
        entry["params"] = int(round(row["params_m"] * 1e6))
        res = row["resolution"]
        if row.get("macs_g") is not None:
            entry["macs"][res] = int(round(row["macs_g"] * 1e9))
        hz = {v: 1000.0 / lat["median_ms"] for v, lat in (row.get("latency") or {}).items()
              if v in COST_VARIANTS and lat.get("median_ms")}
        if hz:
            entry["hz"][res] = hz
    built = {row["method"]: row["options"] for row in bench["rows"] if row.get("options")}
    if built:
        table["_built as the preset trains them"] = "; ".join(
            f"`{m}` with " + ", ".join(f"{k} = {v}" for k, v in opts.items()) for m, opts in built.items())
    table["_machine"] = (f"{bench.get('threads', '?')} torch threads; load average "
                         f"{bench.get('load_average_start')} at the start, {bench.get('load_average_end')} at the end")
    return table
