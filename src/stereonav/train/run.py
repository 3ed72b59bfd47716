"""``stereonav train`` end to end: config.json, the model, the datasets of each stage, then :func:`fit`.

Kept apart from the CLI so that ``stereonav reproduce`` and notebooks call the same thing.
"""

from __future__ import annotations

import json
import random
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from stereonav import __version__
from stereonav.atomic import write_json
from stereonav.configs import Preset, to_dict
from stereonav.errors import CheckpointError, DatasetError

# Entries of config.json that may differ between a run and its --resume (they change speed or
# display, not the numbers).
_VOLATILE = ("world_size", "stereonav_version", "device")
_VOLATILE_TRAIN = ("progress", "num_threads", "num_workers")


def run_config(method: str, data: Path, preset: Preset, modular: bool, grid_n: int, world_size: int,
               device: str, stages) -> dict:
    """The resolved configuration saved as ``OUT/config.json`` (JSON-normalised: lists, not tuples)."""
    return json.loads(json.dumps({
        "method": method,
        "data": str(Path(data).resolve()),
        "modular": modular,
        "grid": grid_n,
        "stages": [{"name": s.name, "epochs": s.epochs, "keys": list(s.keys), "grid_n": s.grid_n} for s in stages],
        "preset": to_dict(preset),
        "world_size": world_size,
        "device": device,
        "stereonav_version": __version__,
    }))


_RETIRED = frozenset({"preset.model.grid_n"})
"""Config keys older runs recorded and the code no longer has (the grid size is the run's ``grid``)."""


def config_differences(saved: dict, new: dict) -> list[str]:
    """The dotted keys where two saved configs differ. A field added since ``saved`` was written,
    at its empty default, and a field retired since (:data:`_RETIRED`) are no difference."""

    def flat(config: dict, prefix: str = "") -> dict:
        out: dict[str, Any] = {}
        for k, v in config.items():
            out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) and v else {f"{prefix}{k}": v})
        return out

    saved, new = flat(json.loads(json.dumps(saved))), flat(json.loads(json.dumps(new)))
    return [k for k in sorted(set(saved) | set(new)) if saved.get(k) != new.get(k)
            and not (k not in saved and new.get(k) in ({}, None)) and k not in _RETIRED]


def check_same_run(saved: dict, new: dict) -> None:
    """--resume must continue the same experiment: everything but the volatile entries must match."""

    def strip(config: dict) -> dict:
        config = json.loads(json.dumps(config))
        for key in _VOLATILE:
            config.pop(key, None)
        for key in _VOLATILE_TRAIN:
            config.get("preset", {}).get("train", {}).pop(key, None)
        return config

    diffs = config_differences(strip(saved), strip(new))
    if diffs:
        raise CheckpointError(
            "--resume with a different configuration than the saved run (differs in: "
            + ", ".join(diffs) + "); use the same flags, or a new --out")


def _seed_everything(seed: int) -> None:
    import numpy as np
    import torch

    random.seed(seed)
    np.random.seed(seed)
    torch.manual_seed(seed)


def build_training_model(method: str, preset: Preset, camera, grid, grid_n: int):
    """The method's model, built for the dataset's camera and grid (from ``stereonav.policy``)."""
    from stereonav.policy import build_model

    overrides = {"camera": camera, "grid": grid, "policy_grid": grid_n, "alpha": preset.model.alpha,
                 **preset.model.options_for(method)}
    from stereonav.errors import ConfigError

    try:
        return build_model(method, **overrides)
    except (TypeError, ValueError) as exc:  # an unknown --model-option field, or a value its config refuses
        raise ConfigError(f"cannot build the {method!r} model: {exc}") from exc


def init_weights(model, checkpoint: Path, method: str, modules: Sequence[str] | None = None) -> dict[str, list[str]]:
    """Copy into ``model`` the tensors of a ``method`` checkpoint whose names and shapes match.

    ``modules``: only names under these prefixes (e.g. ``["perception"]``). Returns the names
    ``loaded`` and those ``skipped`` (a shape that differs, e.g. a goal encoder that reads a waypoint).
    """
    from stereonav.policy.checkpoint import read_checkpoint

    payload = read_checkpoint(checkpoint)
    if payload["method"] != method:
        raise CheckpointError(f"--init-from {checkpoint} is a {payload['method']!r} checkpoint, training {method!r}")
    own = model.state_dict()
    loaded, skipped = [], []
    for name, tensor in payload["state_dict"].items():
        if modules and not any(name == m or name.startswith(m + ".") for m in modules):
            continue
        if name in own and tuple(own[name].shape) == tuple(tensor.shape):
            own[name] = tensor
            loaded.append(name)
        else:
            skipped.append(name)
    if not loaded:
        raise CheckpointError(f"--init-from {checkpoint}: no parameter of {modules or 'the model'} matches this model")
    model.load_state_dict(own)
    return {"loaded": loaded, "skipped": skipped}


def train_method(*, method: str, data: Path, out: Path, preset: Preset, modular: bool = True, grid_n: int = 64,
                 resume: bool = False, device: str | None = None, stop_after_epochs: int | None = None,
                 init_from: Path | None = None, init_modules: Sequence[str] | None = None) -> dict:
    """Train ``method`` on the dataset in ``data`` into the run directory ``out``; returns fit's summary.

    ``init_from``: start from a checkpoint's weights (:func:`init_weights`; ignored on ``resume``,
    which continues from the run's own checkpoint)."""
    import torch

    from stereonav.datasets.grid_dataset import GRID_KEYS, GridDataset
    from stereonav.datasets.torch_dataset import DemoDataset
    from stereonav.train.distributed import broadcast_object, cleanup, init_distributed
    from stereonav.train.stages import plan_stages
    from stereonav.train.trainer import fit

    data, out = Path(data), Path(out)
    if not data.is_dir():
        raise DatasetError(f"dataset directory {data} does not exist")
    if preset.train.num_threads is not None:
        torch.set_num_threads(preset.train.num_threads)
    dist = init_distributed(device)
    try:
        probe = DemoDataset(data, split="all", keys=())
        camera, grid = probe.camera, probe.grid
        if tuple(camera.resolution) != tuple(preset.data.resolution):
            print(f"[train] note: the dataset is {camera.width}×{camera.height}, the {preset.name} preset says "
                  f"{preset.data.resolution[0]}×{preset.data.resolution[1]}; training at the dataset's size",
                  file=sys.stderr)

        _seed_everything(preset.train.seed)
        model = build_training_model(method, preset, camera, grid, grid_n)
        if init_from is not None:
            got = init_weights(model, Path(init_from), method, init_modules)
            print(f"[train] initialised {len(got['loaded'])} tensors from {init_from}"
                  + (f"; {len(got['skipped'])} of another shape left as built" if got["skipped"] else ""),
                  file=sys.stderr)
        stages = plan_stages(method, preset.train, modular=modular, grid_n=grid_n, model=model)
        from stereonav.datasets.schema import missing_keys_message
        from stereonav.train.stages import method_keys

        # e.g. an image method on an image-free dataset: refused before anything is written
        needed = tuple(dict.fromkeys([*method_keys(method), *(k for s in stages for k in s.keys)]))
        problem = missing_keys_message(probe.meta, needed, data, needed_by=f"training {method!r}")
        if problem:
            raise DatasetError(problem)
        guidance = getattr(model.config, "guidance", "none")
        if guidance == "waypoint":
            from stereonav.datasets.grid_dataset import check_waypoint_scenes

            check_waypoint_scenes(probe.meta, data)  # refused before anything is written
        config = run_config(method, data, preset, modular, grid_n, dist.world_size, str(dist.device), stages)
        if init_from is not None:
            config["init_from"] = {"checkpoint": str(Path(init_from).resolve()), "modules": list(init_modules or [])}

        # config.json: checked against the saved one on --resume, written by rank 0 before any epoch.
        config_path = out / "config.json"
        problem = None
        if dist.is_main:
            try:
                if resume and config_path.exists():
                    check_same_run(json.loads(config_path.read_text()), config)
                elif not resume and (out / "checkpoints" / "last.pt").exists():
                    raise CheckpointError(f"{out} holds a run: pass --resume to continue it, or choose another --out")
                out.mkdir(parents=True, exist_ok=True)
                write_json(config_path, config)
            except CheckpointError as exc:
                problem = str(exc)
        problem = broadcast_object(problem, dist)  # every process stops on rank 0's verdict
        if problem:
            raise CheckpointError(problem)

        memory = getattr(model.config, "memory", "none")
        horizon = getattr(model.config, "memory_horizon", None)

        def make_dataset(split: str, keys):
            # the full grid: the model max-pools to its own size (and checks the shape)
            if set(keys) <= set(GRID_KEYS):  # a stage on ground-truth grids: in memory, optionally fused
                return GridDataset(data, split=split, memory=memory, memory_horizon=horizon,
                                   progress=preset.train.progress, guidance=guidance)
            if memory != "none":
                raise ValueError(f"memory {memory!r} fuses ground-truth grids; stage keys {keys} read images")
            return DemoDataset(data, split=split, keys=keys, grid_n=grid.n, guidance=guidance)

        def datasets(stage):
            train = make_dataset("train", stage.keys)
            try:
                val = make_dataset("val", stage.keys)
            except DatasetError:
                print(f"[train] note: {data} has no validation episodes; validation skipped", file=sys.stderr)
                val = None
            return train, val

        def export(path: Path, net, extra: dict) -> None:
            from stereonav.policy.checkpoint import save_checkpoint

            save_checkpoint(path, net, getattr(net, "config", None), method, extra={**extra, "run": config})

        torch.set_float32_matmul_precision("high")
        summary = fit(model, stages, datasets, preset.train, out, resume=resume, dist=dist, export=export,
                      stop_after_epochs=stop_after_epochs, title=f"{method} — {preset.name}")
        summary["is_main"] = dist.is_main
        return summary
    finally:
        cleanup(dist)
