"""The training loop: stages → epochs → steps, with exact resume, validation and logging.

Read top to bottom (cleanrl style). One step is split as in robomimic: ``forward`` (the model
computes its own loss and logs for the current stage) → ``backward`` → ``optimiser step``.

The contract with a model (``stereonav.policy.build_model`` returns one):

* ``model(batch) -> (loss, logs)``: ``batch`` a dict keyed by :mod:`stereonav.constants` names,
  ``loss`` a scalar tensor, ``logs`` a dict of floats / scalar tensors (e.g. ``iou_64``,
  ``action_mse``), averaged over the batch;
* the stage is switched with ``model.set_stage(name)`` (or a ``stage`` attribute).

A run directory::

    OUT/config.json          the resolved configuration (written by the caller, checked on --resume)
    OUT/metrics.jsonl        one line per epoch: stage, epoch, train loss + logs, val loss + logs
    OUT/checkpoints/last.pt  everything --resume needs (model, optimiser, RNGs, position, history)
    OUT/checkpoints/best.pt  the weights with the lowest validation loss of the final stage
    OUT/checkpoints/stage-<name>.pt  the weights at the end of each stage
    OUT/model.pt             the final weights (the model for ``stereonav eval``)
    OUT/tb/                  TensorBoard scalars
    OUT/curves.png           the curves

Exact resume: the sampler's shuffle is a pure function of (seed, stage, epoch)
(``DistributedSampler.set_epoch``), and ``last.pt`` holds the model, the optimiser and every RNG
(torch, CUDA, NumPy, Python) as they were at the end of the last finished epoch, so a resumed
run draws the same batches and the same random numbers as an uninterrupted one. Checkpoints
are untrusted input: they are read with ``torch.load(weights_only=True)`` and hold only
tensors, numbers, strings, lists and dicts.
"""

from __future__ import annotations

import contextlib
import json
import math
import random
import time
from collections.abc import Callable, Sequence, Sized
from dataclasses import dataclass
from pathlib import Path
from typing import Any, cast

import numpy as np
import torch
from torch import nn
from torch.utils.data import DataLoader, Dataset, DistributedSampler, Subset

from stereonav.atomic import torch_save, write_lines
from stereonav.configs import TrainConfig
from stereonav.errors import CheckpointError
from stereonav.train.augment import photometric_augment
from stereonav.train.distributed import DistInfo, all_reduce_sum, barrier
from stereonav.train.stages import Stage

STATE_FORMAT = "stereonav-train-state"
STATE_VERSION = 1

DatasetFactory = Callable[[Stage], "tuple[Dataset, Dataset | None]"]
ExportFn = Callable[[Path, nn.Module, dict], None]


# --------------------------------------------------------------------------------------------
# small pieces


def set_model_stage(model: nn.Module, stage: str) -> None:
    """Switch ``model`` to ``stage`` through whichever interface it has."""
    setter = getattr(model, "set_stage", None)
    if callable(setter):
        setter(stage)
    elif hasattr(model, "stage"):
        cast(Any, model).stage = stage  # a plain attribute, not a parameter or a sub-module
    else:
        raise TypeError(f"{type(model).__name__} has neither set_stage() nor a stage attribute")


def default_export(path: Path, model: nn.Module, extra: dict) -> None:
    """Weights-only file used when the caller gives no exporter (tests, custom models)."""
    _atomic_save({"model": model.state_dict(), "extra": extra}, path)


_atomic_save = torch_save  # a kill mid-write never leaves a torn checkpoint


def _to_device(batch: dict, device: torch.device) -> dict:
    return {k: v.to(device, non_blocking=True) if torch.is_tensor(v) else v for k, v in batch.items()}


def _batch_size(batch: dict) -> int:
    for v in batch.values():
        if torch.is_tensor(v) and v.ndim > 0:
            return int(v.shape[0])
    raise ValueError("batch has no tensor with a batch dimension")


def _as_float(v) -> float:
    return float(v.detach().float().item()) if torch.is_tensor(v) else float(v)


def _autocast(device: torch.device, enabled: bool):
    if not enabled:
        return contextlib.nullcontext()
    return torch.autocast(device_type=device.type, dtype=torch.bfloat16)


def capture_rng() -> dict:
    """Every RNG's state in a ``weights_only``-loadable form (tensors, ints, lists)."""
    np_state = np.random.get_state()
    assert isinstance(np_state, tuple)  # legacy=True, the default, gives the tuple
    kind, keys, pos, has_gauss, cached = np_state
    py_version, py_state, py_gauss = random.getstate()
    state = {
        "torch": torch.get_rng_state(),
        "numpy": {"keys": torch.from_numpy(keys.astype(np.int64)), "pos": int(pos),
                  "has_gauss": int(has_gauss), "cached_gaussian": float(cached), "kind": str(kind)},
        "python": {"version": int(py_version), "state": list(py_state), "gauss": py_gauss},
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def restore_rng(state: dict) -> None:
    torch.set_rng_state(state["torch"])
    n = state["numpy"]
    np.random.set_state((n["kind"], n["keys"].numpy().astype(np.uint32), n["pos"], n["has_gauss"],
                         n["cached_gaussian"]))
    p = state["python"]
    random.setstate((p["version"], tuple(p["state"]), p["gauss"]))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def load_train_state(path: Path) -> dict:
    """Read ``last.pt`` safely (``weights_only=True``) and check that it is a training state."""
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 — any unpickling failure means "not a state we trust"
        raise CheckpointError(f"cannot read training state {path}: {exc}") from exc
    if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
        raise CheckpointError(f"{path} is not a stereonav training state (format {STATE_FORMAT!r} expected)")
    if state.get("version") != STATE_VERSION:
        raise CheckpointError(f"{path} has training-state version {state.get('version')}, expected {STATE_VERSION}")
    return state


def _saved_at_stage_end(state: dict) -> bool:
    """Whether a ``last.pt`` state was written after its stage's last epoch (its optimiser is spent)."""
    plan, si = state["plan"], int(state["stage_index"])
    return si < len(plan) and int(state["epoch_in_stage"]) >= int(plan[si]["epochs"])


def portable_train_state(src: Path, dst: Path) -> bool:
    """Write ``src`` (a ``last.pt``) to ``dst`` as small as an exact ``--resume`` allows; True if it shrank.

    Saved at the end of a stage, the state's optimiser is never read again (the next stage sets up
    a fresh one), so ``dst`` leaves it out: the model, RNGs, position and history alone, about a
    third of the file for Adam. A state saved mid-stage is copied whole. For carrying a long run
    to another machine (docs/training.md, "Resuming on another machine").
    """
    state = load_train_state(src)
    finished_stage = _saved_at_stage_end(state)
    if finished_stage:
        state["optimizer"] = {}
    _atomic_save(state, Path(dst))
    return finished_stage


def make_optimizer(model: nn.Module, cfg: TrainConfig) -> torch.optim.Optimizer:
    """Adam over the parameters the current stage trains (the paper: lr 1e-3)."""
    fn = getattr(model, "stage_parameters", None)
    params = list(fn()) if callable(fn) else [p for p in model.parameters() if p.requires_grad]
    if not params:
        raise ValueError("the model has no trainable parameters in this stage")
    return torch.optim.Adam(params, lr=cfg.lr, weight_decay=cfg.weight_decay)


LR_SCHEDULES = ("constant", "cosine")


def epoch_lr(cfg: TrainConfig, epoch: int, epochs: int) -> float:
    """The learning rate of epoch ``epoch`` (0-based) of a stage of ``epochs`` epochs.

    A pure function of the position, so that ``--resume`` needs no scheduler state.
    """
    if cfg.lr_schedule == "constant":
        return cfg.lr
    if cfg.lr_schedule == "cosine":
        return cfg.lr * 0.5 * (1.0 + math.cos(math.pi * epoch / max(1, epochs)))
    raise ValueError(f"unknown lr_schedule {cfg.lr_schedule!r}; choose one of {', '.join(LR_SCHEDULES)}")


def _size(ds: Dataset) -> int:
    """Its number of samples: every map-style dataset has __len__, which torch's Dataset does not declare."""
    return len(cast(Sized, ds))


def _running_stats(m: nn.modules.batchnorm._BatchNorm) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    if m.running_mean is None or m.running_var is None or m.num_batches_tracked is None:
        raise ValueError(f"{type(m).__name__} keeps no running statistics to recalibrate")
    return m.running_mean, m.running_var, m.num_batches_tracked


@torch.no_grad()
def recalibrate_batchnorm(model: nn.Module, dataset: Dataset, samples: int, batch_size: int, seed: int,
                          device: torch.device) -> int:
    """Re-estimate every BatchNorm's running mean / variance over ``samples`` random samples of
    ``dataset`` as an exact average (``momentum=None``) under the current weights; returns the
    number of BatchNorm layers reset. The sample choice is a pure function of ``seed``.

    Only the statistics change: no weight moves, and modules that a stage keeps in eval mode
    (frozen parts) keep theirs.
    """
    norms = [m for m in model.modules() if isinstance(m, nn.modules.batchnorm._BatchNorm) and m.training]
    if not norms or samples <= 0 or _size(dataset) == 0:
        return 0
    saved: list[tuple[float | None, torch.Tensor, torch.Tensor, torch.Tensor]] = []
    for m in norms:
        mean, var, count = _running_stats(m)
        saved.append((m.momentum, mean.clone(), var.clone(), count.clone()))
    ran: set[int] = set()
    hooks = [m.register_forward_pre_hook(lambda mod, _inp: ran.add(id(mod))) for m in norms]
    for m in norms:
        m.reset_running_stats()
        m.momentum = None  # cumulative moving average = the plain mean over the batches seen
    g = torch.Generator().manual_seed(int(seed))
    order = torch.randperm(_size(dataset), generator=g)[:samples].tolist()
    bs = max(2, batch_size)
    loader = DataLoader(Subset(dataset, order), batch_size=bs, shuffle=False,
                        drop_last=len(order) % bs == 1)
    try:
        for batch in loader:
            model(_to_device(batch, device))  # the stage's own forward: every layer it trains runs
    finally:
        for h in hooks:
            h.remove()
        for m, (momentum, mean, var, count) in zip(norms, saved):
            m.momentum = momentum
            if id(m) not in ran:  # not on this stage's path: its statistics stay as they were
                running_mean, running_var, batches = _running_stats(m)
                running_mean.copy_(mean)
                running_var.copy_(var)
                batches.copy_(count)
    return sum(id(m) in ran for m in norms)


def _strided(ds: Dataset | None, stride: int, offset: int = 0) -> Dataset | None:
    """Every ``stride``-th sample from ``offset``: epoch e trains on offset e mod stride, so that
    ``stride`` consecutive epochs together see every frame once."""
    if ds is None or stride <= 1:
        return ds
    return Subset(ds, range(offset % stride, _size(ds), stride))


def _train_loader(ds: Dataset, cfg: TrainConfig, dist: DistInfo, seed: int) -> DataLoader:
    # DistributedSampler also serves the single process (num_replicas=1): its permutation is a
    # pure function of (seed, epoch), which is what makes --resume exact. The global batch is
    # split evenly over the processes.
    sampler: DistributedSampler = DistributedSampler(ds, num_replicas=dist.world_size, rank=dist.rank, shuffle=True, seed=seed,
                                 drop_last=False)
    per_rank = max(1, cfg.batch_size // dist.world_size)
    # BatchNorm cannot train on a batch of one sample: drop a last batch of exactly one.
    drop_single = per_rank > 1 and len(sampler) > 1 and len(sampler) % per_rank == 1
    return DataLoader(ds, batch_size=per_rank, sampler=sampler, num_workers=cfg.num_workers,
                      pin_memory=dist.device.type == "cuda", generator=torch.Generator(), drop_last=drop_single)


def _val_loader(ds: Dataset | None, cfg: TrainConfig, dist: DistInfo) -> DataLoader | None:
    if ds is None or _size(ds) == 0:
        return None
    # Every sample exactly once over all processes (no padding, unlike DistributedSampler).
    shard = Subset(ds, range(dist.rank, _size(ds), dist.world_size)) if dist.distributed else ds
    per_rank = max(1, cfg.batch_size // dist.world_size)
    return DataLoader(shard, batch_size=per_rank, shuffle=False, num_workers=cfg.num_workers,
                      pin_memory=dist.device.type == "cuda")


# --------------------------------------------------------------------------------------------
# one step, one epoch


def train_step(model: nn.Module, batch: dict, optimizer: torch.optim.Optimizer, cfg: TrainConfig,
               device: torch.device) -> tuple[float, dict[str, float]]:
    """forward (loss + logs) → backward → optimiser step. Returns the batch's loss and logs."""
    with _autocast(device, cfg.amp):
        loss, logs = model(batch)
    if not torch.isfinite(loss):
        raise FloatingPointError(f"non-finite training loss {loss.item()}")
    optimizer.zero_grad(set_to_none=True)
    loss.float().backward()
    if cfg.grad_clip is not None:
        nn.utils.clip_grad_norm_([p for g in optimizer.param_groups for p in g["params"]], cfg.grad_clip)
    optimizer.step()
    return _as_float(loss), {k: _as_float(v) for k, v in logs.items()}


class _Mean:
    """Sample-weighted means of the loss and every log, summed over processes at the end."""

    def __init__(self) -> None:
        self.sums: dict[str, float] = {}
        self.count = 0

    def add(self, loss: float, logs: dict[str, float], n: int) -> None:
        self.count += n
        for k, v in {"loss": loss, **logs}.items():
            self.sums[k] = self.sums.get(k, 0.0) + v * n

    def result(self, dist: DistInfo) -> dict[str, float]:
        keys = sorted(self.sums)
        if dist.distributed:
            # Every rank runs the same model, so the set of log keys is the same on all of them.
            packed = torch.tensor([self.count] + [self.sums[k] for k in keys], dtype=torch.float64)
            packed = all_reduce_sum(packed, dist)
            count, values = float(packed[0]), packed[1:].tolist()
        else:
            count, values = float(self.count), [self.sums[k] for k in keys]
        return {k: v / max(count, 1.0) for k, v in zip(keys, values)}


def train_one_epoch(model, loader, optimizer, cfg: TrainConfig, dist: DistInfo, desc: str) -> dict[str, float]:
    from tqdm.auto import tqdm

    model.train()
    mean = _Mean()
    bar = tqdm(loader, desc=desc, leave=False, disable=not (cfg.progress and dist.is_main), dynamic_ncols=True)
    for batch in bar:
        batch = photometric_augment(batch, cfg.photometric_augmentation)
        batch = _to_device(batch, dist.device)
        loss, logs = train_step(model, batch, optimizer, cfg, dist.device)
        mean.add(loss, logs, _batch_size(batch))
        bar.set_postfix(loss=f"{loss:.4f}")
    bar.close()
    return mean.result(dist)


@torch.no_grad()
def evaluate(model: nn.Module, loader: DataLoader, cfg: TrainConfig, dist: DistInfo) -> dict[str, float]:
    """Mean loss and logs over the validation split (the model in eval mode: BatchNorm running stats)."""
    model.eval()
    mean = _Mean()
    for batch in loader:
        batch = _to_device(batch, dist.device)
        with _autocast(dist.device, cfg.amp):
            loss, logs = model(batch)
        mean.add(_as_float(loss), {k: _as_float(v) for k, v in logs.items()}, _batch_size(batch))
    model.train()
    return mean.result(dist)


# --------------------------------------------------------------------------------------------
# the run


@dataclass
class RunPaths:
    out: Path

    @property
    def checkpoints(self) -> Path:
        return self.out / "checkpoints"

    @property
    def last(self) -> Path:
        return self.checkpoints / "last.pt"

    @property
    def best(self) -> Path:
        return self.checkpoints / "best.pt"

    def stage(self, name: str) -> Path:
        return self.checkpoints / f"stage-{name}.pt"

    @property
    def model(self) -> Path:
        return self.out / "model.pt"

    @property
    def metrics(self) -> Path:
        return self.out / "metrics.jsonl"

    @property
    def curves(self) -> Path:
        return self.out / "curves.png"

    @property
    def tb(self) -> Path:
        return self.out / "tb"


def _write_metrics(path: Path, history: list[dict]) -> None:
    write_lines(path, (json.dumps(r) for r in history))


@dataclass
class _ResumePoint:
    """Where a run starts: its past epochs, best so far, and the saved state to restore (or None)."""

    history: list[dict]
    best: dict
    stage: int = 0
    epoch: int = 0
    pending: dict | None = None


def _resume_point(paths: RunPaths, resume: bool, plan: list[dict], model: nn.Module,
                  stages: Sequence[Stage]) -> _ResumePoint:
    start = _ResumePoint(history=[], best={"val_loss": math.inf, "global_epoch": 0})
    if paths.last.exists() and not resume:
        raise CheckpointError(f"{paths.last} exists: pass --resume to continue that run, or choose another --out")
    if not (resume and paths.last.exists()):
        return start
    pending = load_train_state(paths.last)
    if pending["plan"] != plan:
        raise CheckpointError(f"{paths.last} was written for stages {pending['plan']}, this run plans {plan}")
    model.load_state_dict(pending["model"])
    start = _ResumePoint(list(pending["history"]), dict(pending["best"]), int(pending["stage_index"]),
                         int(pending["epoch_in_stage"]), pending)
    if _saved_at_stage_end(pending):  # its plan is this run's (checked above)
        start.stage, start.epoch = start.stage + 1, 0
        pending["optimizer"] = None
    return start


@dataclass
class _StageSetup:
    train_full: Any
    val_loader: Any
    optimizer: torch.optim.Optimizer
    model: nn.Module
    """What trains: the model, or its DDP wrapper."""
    shuffle_seed: int


def _set_stage_up(raw_model: nn.Module, stage: Stage, si: int, datasets: DatasetFactory, cfg: TrainConfig,
                  dist: DistInfo, set_stage: Callable[[nn.Module, str], None]) -> _StageSetup:
    """The model's mode, the stage's data, a fresh optimiser and the DDP wrapper."""
    set_stage(raw_model, stage.name)
    _cache_frozen_outputs(raw_model, cfg)
    train_full, val_ds = datasets(stage)
    val_ds = _strided(val_ds, cfg.val_frame_stride)  # a fixed subset: epochs stay comparable
    if _size(train_full) < max(1, cfg.frame_stride):
        raise ValueError(f"stage {stage.name!r}: the training split has {_size(train_full)} samples, "
                         f"fewer than the frame stride {cfg.frame_stride}")
    val_loader = _val_loader(val_ds, cfg, dist)
    optimizer = make_optimizer(raw_model, cfg)
    model: nn.Module = raw_model
    if dist.distributed:
        from torch.nn.parallel import DistributedDataParallel as DDP

        model = DDP(raw_model, device_ids=[dist.device.index] if dist.device.type == "cuda" else None,
                    find_unused_parameters=True)
    return _StageSetup(train_full, val_loader, optimizer, model, cfg.seed + 1000 * si)


def _cache_frozen_outputs(model: nn.Module, cfg: TrainConfig | None) -> None:
    """Turn on (or, with ``cfg`` None, off) the model's cache of its frozen part's outputs, if it has one
    (a depth baseline's policy stage): ``TrainConfig.frozen_cache_gib``; off under photometric augmentation,
    where no two epochs see the same images."""
    fn = getattr(model, "cache_frozen_outputs", None)
    if not callable(fn):
        return
    fn(0 if cfg is None or cfg.photometric_augmentation > 0 else int(cfg.frozen_cache_gib * 2**30))


def _train_epoch(raw_model: nn.Module, setup: _StageSetup, stage: Stage, si: int, epoch: int, global_epoch: int,
                 cfg: TrainConfig, dist: DistInfo) -> dict:
    """One epoch of ``stage``: the strided training subset, the lr of the schedule, then validation."""
    t0 = time.perf_counter()
    train_ds = _strided(setup.train_full, cfg.frame_stride, offset=epoch)
    assert train_ds is not None  # a subset of train_full, which is never None
    train_loader = _train_loader(train_ds, cfg, dist, seed=setup.shuffle_seed)
    sampler = train_loader.sampler
    assert isinstance(sampler, DistributedSampler)  # _train_loader's
    sampler.set_epoch(epoch)  # the shuffle of (seed, stage, epoch)
    train_loader.generator.manual_seed(setup.shuffle_seed * 100_003 + epoch)  # worker seeds, likewise
    for group in setup.optimizer.param_groups:
        group["lr"] = epoch_lr(cfg, epoch, stage.epochs)
    train = train_one_epoch(setup.model, train_loader, setup.optimizer, cfg, dist,
                            desc=f"{stage.name} {epoch + 1}/{stage.epochs}")
    if cfg.bn_recalibration_samples > 0:
        recalibrate_batchnorm(raw_model, setup.train_full, cfg.bn_recalibration_samples, max(64, cfg.batch_size),
                              seed=setup.shuffle_seed * 7 + epoch, device=dist.device)
    train_seconds = time.perf_counter() - t0
    val = evaluate(raw_model, setup.val_loader, cfg, dist) if setup.val_loader is not None else {}
    seconds = time.perf_counter() - t0
    return {
        "stage": stage.name, "stage_index": si, "epoch": epoch + 1, "global_epoch": global_epoch,
        "train_loss": train.pop("loss"), "val_loss": val.pop("loss", None),
        "train": train, "val": val, "train_samples": _size(train_ds), "seconds": seconds,
        "samples_per_s": _size(train_ds) / train_seconds if train_seconds > 0 else None,
    }


def _save_epoch(record: dict, raw_model: nn.Module, optimizer, paths: RunPaths, plan: list[dict], history: list[dict],
                best: dict, last_stage: bool, export: ExportFn, writer) -> dict:
    """After an epoch (main process): the best model, the resumable state, metrics.jsonl, TensorBoard; returns best."""
    criterion = record["val_loss"] if record["val_loss"] is not None else record["train_loss"]
    if last_stage and criterion < best["val_loss"]:
        best = {"val_loss": criterion, "global_epoch": record["global_epoch"]}
        export(paths.best, raw_model, {"stage": record["stage"], "global_epoch": record["global_epoch"],
                                       "val_loss": criterion})
    _atomic_save({
        "format": STATE_FORMAT, "version": STATE_VERSION, "plan": plan,
        "stage_index": record["stage_index"], "epoch_in_stage": record["epoch"],
        "model": raw_model.state_dict(), "optimizer": optimizer.state_dict(),
        "rng": capture_rng(), "history": history, "best": best,
    }, paths.last)
    with paths.metrics.open("a") as f:
        f.write(json.dumps(record) + "\n")
    stage, step = record["stage"], record["global_epoch"]
    writer.add_scalar(f"{stage}/train/loss", record["train_loss"], step)
    for k, v in record["train"].items():
        writer.add_scalar(f"{stage}/train/{k}", v, step)
    if record["val_loss"] is not None:
        writer.add_scalar(f"{stage}/val/loss", record["val_loss"], step)
    for k, v in record["val"].items():
        writer.add_scalar(f"{stage}/val/{k}", v, step)
    writer.add_scalar("speed/train_samples_per_s", record["samples_per_s"] or 0.0, step)
    writer.flush()
    _log_line(record)
    return best


def fit(
    model: nn.Module,
    stages: Sequence[Stage],
    datasets: DatasetFactory,
    cfg: TrainConfig,
    out_dir: str | Path,
    *,
    resume: bool = False,
    dist: DistInfo | None = None,
    export: ExportFn = default_export,
    set_stage: Callable[[nn.Module, str], None] = set_model_stage,
    stop_after_epochs: int | None = None,
    title: str = "",
) -> dict:
    """Train ``model`` through ``stages``; returns a summary (``finished``, ``history``, paths).

    ``datasets(stage)`` returns ``(train, val)`` datasets holding the stage's keys (``val`` may
    be ``None``). ``export(path, model, extra)`` writes a loadable model file (the caller's
    checkpoint format). ``stop_after_epochs`` ends this invocation after that many epochs (the
    state is saved; ``resume=True`` continues) — for time-sliced jobs and the resume tests.
    The caller seeds torch before building the model and writes ``config.json``.

    Per stage: set it up (:func:`_set_stage_up`) with the stage's optimisation
    (``cfg.for_stage``: ``TrainConfig.stage_overrides``), then per epoch train and validate
    (:func:`_train_epoch`) and save (:func:`_save_epoch`); at the stage's end its checkpoint and
    the curves; at the run's end ``model.pt``.
    """
    dist = dist or DistInfo()
    paths = RunPaths(Path(out_dir))
    raw_model = model.to(dist.device)
    stage_offsets = [sum(s.epochs for s in stages[:i]) for i in range(len(stages))]
    plan = [{"name": s.name, "epochs": s.epochs} for s in stages]
    start = _resume_point(paths, resume, plan, raw_model, stages)
    history, best, pending = start.history, start.best, start.pending

    writer = None
    if dist.is_main:
        paths.checkpoints.mkdir(parents=True, exist_ok=True)
        _write_metrics(paths.metrics, history)  # drop lines of epochs past the saved state
        from torch.utils.tensorboard import SummaryWriter

        writer = SummaryWriter(str(paths.tb), purge_step=len(history) + 1 if resume else None)

    epochs_this_run = 0
    stopped = False
    for si in range(start.stage, len(stages)):
        if stop_after_epochs is not None and epochs_this_run >= stop_after_epochs:
            stopped = True  # stopped at a stage boundary: no need to set the next stage up
            break
        stage = stages[si]
        here = pending if si == start.stage else None  # the saved state, when it resumes in this stage
        if here is not None and start.epoch == 0:
            restore_rng(here["rng"])  # a stage boundary: the uninterrupted run sets up from here too
        stage_cfg = cfg.for_stage(stage.name)  # TrainConfig.stage_overrides
        setup = _set_stage_up(raw_model, stage, si, datasets, stage_cfg, dist, set_stage)
        first_epoch = 0
        if here is not None and start.epoch > 0:
            setup.optimizer.load_state_dict(here["optimizer"])
            first_epoch = start.epoch
            restore_rng(here["rng"])  # mid-stage: the uninterrupted run went straight into this epoch
        pending = pending if here is None else None

        for epoch in range(first_epoch, stage.epochs):
            if stop_after_epochs is not None and epochs_this_run >= stop_after_epochs:
                stopped = True
                break
            record = _train_epoch(raw_model, setup, stage, si, epoch, stage_offsets[si] + epoch + 1, stage_cfg, dist)
            history.append(record)
            epochs_this_run += 1
            if dist.is_main:
                best = _save_epoch(record, raw_model, setup.optimizer, paths, plan, history, best,
                                   si == len(stages) - 1, export, writer)
            barrier(dist)
        if stopped:
            break

        if dist.is_main:  # the end of the stage
            if cfg.keep_stage_checkpoints:
                export(paths.stage(stage.name), raw_model, {"stage": stage.name, "global_epoch": len(history)})
            from stereonav.train.curves import plot_curves

            plot_curves(history, paths.curves, title=title)
        barrier(dist)

    _cache_frozen_outputs(raw_model, None)  # the trained model leaves with no memo of its frames
    finished = not stopped
    if dist.is_main:
        if finished:
            export(paths.model, raw_model, {"stage": stages[-1].name if stages else None,
                                            "global_epoch": len(history)})
        elif history:  # a finished stage has drawn them already
            from stereonav.train.curves import plot_curves

            plot_curves(history, paths.curves, title=title)
        assert writer is not None  # opened by the main process
        writer.close()
    barrier(dist)
    return {"finished": finished, "history": history, "best": best, "out": str(paths.out),
            "model": str(paths.model) if finished else None}


def _log_line(record: dict) -> None:
    import sys

    val = "" if record["val_loss"] is None else f"  val {record['val_loss']:.4f}"
    extras = "  ".join(f"{k} {v:.4f}" for k, v in record["val"].items())
    print(f"[train] {record['stage']} epoch {record['epoch']} (#{record['global_epoch']}): "
          f"train {record['train_loss']:.4f}{val}  {extras}  {record['seconds']:.1f}s", file=sys.stderr, flush=True)
