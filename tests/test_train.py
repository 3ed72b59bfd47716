"""The training machinery, proven on a tiny stand-in model and an in-memory dataset (fast, no data on disk)."""

from __future__ import annotations

import json
import os
import pickle
import socket
from pathlib import Path

import pytest
import torch
from torch import nn
from torch.utils.data import Dataset

from stereonav.configs import PRESET_NAMES, TrainConfig, from_dict, get_preset, to_dict
from stereonav.constants import ACTION, GOAL, LEFT, RIGHT, VOXELS
from stereonav.errors import CheckpointError
from stereonav.train import plan_stages
from stereonav.train.stages import Stage
from stereonav.train.trainer import STATE_FORMAT, fit, load_train_state, portable_train_state

pytestmark = pytest.mark.usefixtures("one_thread")


# ------------------------------------------------------------------ stand-ins


class ToyData(Dataset):
    """A learnable problem: voxels and action are fixed linear functions of the images and goal."""

    def __init__(self, n: int, seed: int = 0):
        g = torch.Generator().manual_seed(seed)
        self.left = torch.rand(n, 3, 4, 4, generator=g)
        self.right = torch.rand(n, 3, 4, 4, generator=g)
        self.goal = torch.rand(n, 3, generator=g)
        w = torch.linspace(-1, 1, 96 * 8).reshape(96, 8)
        feats = torch.cat([self.left.flatten(1), self.right.flatten(1)], 1)  # (n, 96)
        self.voxels = (feats @ w > 0).float().reshape(n, 2, 2, 2)
        self.action = torch.stack([self.voxels.flatten(1).mean(1), self.goal[:, 1] - self.goal[:, 2]], 1)

    def __len__(self) -> int:
        return len(self.goal)

    def __getitem__(self, i: int) -> dict:
        return {LEFT: self.left[i], RIGHT: self.right[i], GOAL: self.goal[i], VOXELS: self.voxels[i],
                ACTION: self.action[i]}


class ToyModel(nn.Module):
    """perception: images → voxel logits (IoU); policy: GT voxels + goal → action (MSE); joint: both."""

    def __init__(self, dropout: float = 0.2):
        super().__init__()
        self.perception = nn.Linear(96, 8)
        self.drop = nn.Dropout(dropout)  # consumes the global RNG: exact resume must restore it
        self.policy = nn.Sequential(nn.Linear(8 + 3, 16), nn.ReLU(), nn.Linear(16, 2))
        self.stage = "joint"

    def set_stage(self, stage: str) -> None:
        self.stage = stage

    def forward(self, batch: dict):
        logs = {}
        loss = torch.zeros(())
        if self.stage in ("perception", "joint"):
            x = torch.cat([batch[LEFT].flatten(1), batch[RIGHT].flatten(1)], 1)
            p = torch.sigmoid(self.perception(self.drop(x)))  # (B, 8)
            g = batch[VOXELS].flatten(1)
            # per-sample soft IoU, then the batch mean: a mean over samples, so that DDP's averaged
            # gradients equal one process's on the whole batch
            iou = 1 - ((p * g).sum(1) + 1) / ((p + g - p * g).sum(1) + 1)
            loss = loss + iou.mean()
            logs["iou_2"] = ((p > 0.5) & (g > 0.5)).sum() / (((p > 0.5) | (g > 0.5)).sum() + 1e-9)
        if self.stage in ("policy", "joint"):
            occ = batch[VOXELS].flatten(1) if self.stage == "policy" else p
            a = self.policy(torch.cat([occ, batch[GOAL]], 1))
            mse = ((a - batch[ACTION]) ** 2).mean()
            loss = loss + (0.1 if self.stage == "joint" else 1.0) * mse
            logs["action_mse"] = mse.detach()
        return loss, logs


def toy_datasets(n_train: int = 24, n_val: int = 8):
    train, val = ToyData(n_train, seed=1), ToyData(n_val, seed=2)
    return lambda stage: (train, val)


def toy_stages(epochs=(2, 2, 2)) -> list[Stage]:
    return plan_stages("snn", TrainConfig(perception_epochs=epochs[0], policy_epochs=epochs[1],
                                          joint_epochs=epochs[2]))


CFG = TrainConfig(batch_size=8, lr=1e-2, progress=False)


def run_toy(out: Path, *, stages=None, resume=False, stop_after=None, model=None, cfg=CFG):
    if model is None:
        torch.manual_seed(0)
        model = ToyModel()
    return fit(model, stages or toy_stages(), toy_datasets(), cfg, out, resume=resume,
               stop_after_epochs=stop_after), model


def losses(history):
    return [(r["stage"], r["epoch"], r["train_loss"], r["val_loss"], r["val"]) for r in history]


# ------------------------------------------------------------------ presets and plans


def test_presets_round_trip_and_paper_numbers():
    for name in PRESET_NAMES:
        p = get_preset(name)
        assert from_dict(json.loads(json.dumps(to_dict(p)))) == p
    paper = get_preset("paper")
    assert (paper.train.perception_epochs, paper.train.policy_epochs, paper.train.joint_epochs) == (150, 50, 300)
    assert paper.data.resolution == (672, 376) and paper.data.episodes_per_scene == 100
    assert paper.train.lr == 1e-3 and paper.model.alpha == 0.1
    assert get_preset("cpu").data.resolution == (336, 188)
    with pytest.raises(ValueError, match="unknown preset 'gpu'"):
        get_preset("gpu")
    with pytest.raises(ValueError, match="epocs"):
        from_dict({**to_dict(paper), "train": {**to_dict(paper)["train"], "epocs": 3}})


def test_plan_stages_follows_the_paper_and_the_ablations():
    cfg = TrainConfig(perception_epochs=3, policy_epochs=2, joint_epochs=5, depth_epochs=4)
    snn = plan_stages("snn", cfg)
    assert [(s.name, s.epochs) for s in snn] == [("perception", 3), ("policy", 2), ("joint", 5)]
    assert snn[1].keys == (VOXELS, GOAL, ACTION)  # the policy learns on ground-truth grids
    assert LEFT in snn[0].keys and RIGHT in snn[0].keys and VOXELS in snn[0].keys
    assert [(s.name, s.epochs) for s in plan_stages("snn", cfg, modular=False)] == [("joint", 5)]
    g16 = plan_stages("snn", cfg, grid_n=16)
    assert [(s.name, s.grid_n) for s in g16] == [("perception", 16), ("policy", 16), ("joint", 16)]
    assert [(s.name, s.grid_n) for s in plan_stages("gt-grid", cfg, grid_n=4)] == [("policy", 4)]
    with pytest.raises(ValueError, match="no voxel grid"):
        plan_stages("resnet", cfg, grid_n=16)
    assert [s.name for s in plan_stages("stereo-depth", cfg)] == ["depth", "policy"]
    stereo_own = TrainConfig(depth_epochs=4, stereo_depth_epochs=2)
    assert [(s.name, s.epochs) for s in plan_stages("stereo-depth", stereo_own)] == [("depth", 2), ("policy", 50)]
    assert [(s.name, s.epochs) for s in plan_stages("mono-depth", stereo_own)] == [("depth", 4), ("policy", 50)]
    assert [s.name for s in plan_stages("mono-depth", cfg)] == ["depth", "policy"]
    assert [s.name for s in plan_stages("resnet", cfg)] == ["policy"]
    assert [s.name for s in plan_stages("snn", TrainConfig(perception_epochs=0))] == ["policy", "joint"]
    with pytest.raises(ValueError, match="grid size"):
        plan_stages("snn", cfg, grid_n=32)
    with pytest.raises(ValueError, match="no-modular"):
        plan_stages("resnet", cfg, modular=False)
    with pytest.raises(ValueError, match="cannot train"):
        plan_stages("expert", cfg)


# ------------------------------------------------------------------ the loop


def test_fit_writes_the_run_directory_and_learns(tmp_path):
    summary, _ = run_toy(tmp_path, stages=toy_stages((3, 4, 2)))
    assert summary["finished"]
    for rel in ("checkpoints/last.pt", "checkpoints/best.pt", "checkpoints/stage-perception.pt",
                "checkpoints/stage-policy.pt", "checkpoints/stage-joint.pt", "model.pt", "curves.png"):
        assert (tmp_path / rel).is_file(), rel
    assert list((tmp_path / "tb").glob("events.out.tfevents.*"))
    lines = [json.loads(x) for x in (tmp_path / "metrics.jsonl").read_text().splitlines()]
    assert [(r["stage"], r["epoch"]) for r in lines] == (
        [("perception", e) for e in (1, 2, 3)] + [("policy", e) for e in (1, 2, 3, 4)] + [("joint", 1), ("joint", 2)])
    assert [r["global_epoch"] for r in lines] == list(range(1, 10))
    assert "iou_2" in lines[0]["val"] and "action_mse" in lines[3]["val"] and "iou_2" in lines[-1]["val"]
    perception = [r["train_loss"] for r in lines if r["stage"] == "perception"]
    policy = [r["train_loss"] for r in lines if r["stage"] == "policy"]
    assert perception[-1] < perception[0] and policy[-1] < policy[0]
    state = load_train_state(tmp_path / "checkpoints/last.pt")
    assert state["format"] == STATE_FORMAT and state["stage_index"] == 2 and state["epoch_in_stage"] == 2
    assert len(state["history"]) == 9


@pytest.mark.parametrize("kill_after", [2, 3])  # at the perception→policy boundary, and mid-stage
def test_resume_continues_exactly(tmp_path, kill_after):
    full, full_model = run_toy(tmp_path / "full")
    part, _ = run_toy(tmp_path / "part", stop_after=kill_after)
    assert not part["finished"] and len(part["history"]) == kill_after
    assert not (tmp_path / "part/model.pt").exists()
    torch.manual_seed(123)  # a fresh process: another initialisation, another global RNG state
    resumed, resumed_model = run_toy(tmp_path / "part", resume=True, stop_after=2, model=ToyModel())
    resumed, resumed_model = run_toy(tmp_path / "part", resume=True, model=ToyModel())
    assert resumed["finished"]
    assert losses(resumed["history"]) == losses(full["history"])
    for (k, a), b in zip(full_model.state_dict().items(), resumed_model.state_dict().values()):
        assert torch.equal(a, b), k
    lines = (tmp_path / "part/metrics.jsonl").read_text().splitlines()
    assert [json.loads(x)["train_loss"] for x in lines] == [r["train_loss"] for r in full["history"]]


def test_a_portable_state_resumes_exactly_and_drops_only_a_finished_stage_s_optimiser(tmp_path):
    full, full_model = run_toy(tmp_path / "full")
    run_toy(tmp_path / "part", stop_after=2)  # the perception stage (2 epochs) has just ended
    last = tmp_path / "part/checkpoints/last.pt"
    carried = tmp_path / "carried.pt"
    assert portable_train_state(last, carried)
    assert load_train_state(carried)["optimizer"] == {} and load_train_state(last)["optimizer"]
    carried.replace(last)
    torch.manual_seed(123)
    resumed, resumed_model = run_toy(tmp_path / "part", resume=True, model=ToyModel())
    assert losses(resumed["history"]) == losses(full["history"])
    for (k, a), b in zip(full_model.state_dict().items(), resumed_model.state_dict().values()):
        assert torch.equal(a, b), k

    run_toy(tmp_path / "mid", stop_after=3)  # one epoch into the policy stage: its optimiser is needed
    mid = tmp_path / "mid/checkpoints/last.pt"
    assert not portable_train_state(mid, tmp_path / "mid.pt")
    kept, whole = load_train_state(tmp_path / "mid.pt")["optimizer"], load_train_state(mid)["optimizer"]
    assert kept["state"] and kept["state"].keys() == whole["state"].keys()


def test_carry_run_script_packs_a_reproduction_that_resumes_elsewhere(tmp_path, monkeypatch):
    """scripts/carry_run.py OUT DEST: every run's resumable state (slim at a stage's end) and every
    begun evaluation; put back over a new OUT, the run goes on as if never stopped."""
    import runpy
    import shutil
    import sys

    full, _ = run_toy(tmp_path / "full")
    out = tmp_path / "repro"
    run_toy(out / "train" / "snn", stop_after=2)
    (out / "train" / "snn" / "config.json").write_text('{"method": "snn"}')  # stereonav train's, not fit's
    (out / "reproduce.json").write_text("{}")
    (out / "eval" / "planner-gt").mkdir(parents=True)
    (out / "eval" / "planner-gt" / "episodes.jsonl").write_text('{"episode": 0}\n{"episode": 1}\n')
    script = Path(__file__).resolve().parents[1] / "scripts" / "carry_run.py"
    monkeypatch.setattr(sys, "argv", ["carry_run.py", str(out), str(tmp_path / "carried")])
    with pytest.raises(SystemExit) as done:
        runpy.run_path(str(script), run_name="__main__")
    assert done.value.code == 0
    carried = tmp_path / "carried"
    assert sorted(p.name for p in (carried / "train" / "snn").iterdir()) == ["checkpoints", "config.json",
                                                                              "metrics.jsonl"]
    assert load_train_state(carried / "train/snn/checkpoints/last.pt")["optimizer"] == {}
    assert sorted(p.name for p in (carried / "train/snn/checkpoints").iterdir()) == ["last.pt", "stage-perception.pt"]
    assert (carried / "eval/planner-gt/episodes.jsonl").read_text().count("\n") == 2
    assert not (carried / "reproduce.json").exists()  # a new machine collects and marks its own stages

    shutil.rmtree(out)
    shutil.copytree(carried, out)
    torch.manual_seed(123)
    resumed, _ = run_toy(out / "train" / "snn", resume=True, model=ToyModel())
    assert losses(resumed["history"]) == losses(full["history"])


class _Recording(Dataset):
    def __init__(self, inner):
        self.inner, self.seen = inner, []

    def __len__(self):
        return len(self.inner)

    def __getitem__(self, i):
        self.seen.append(int(i))
        return self.inner[i]


def test_frame_stride_rotates_so_stride_epochs_see_every_frame_once(tmp_path):
    train, val = _Recording(ToyData(23, seed=1)), ToyData(8, seed=2)
    cfg = TrainConfig(batch_size=4, frame_stride=3, progress=False)
    torch.manual_seed(0)
    summary = fit(ToyModel(), toy_stages((3, 0, 0)), lambda stage: (train, val), cfg, tmp_path)
    assert sorted(train.seen) == list(range(23))
    assert [r["train_samples"] for r in summary["history"]] == [8, 8, 7]


def test_a_stage_override_sets_that_stage_s_stride_and_lr_only(tmp_path, monkeypatch):
    import stereonav.train.trainer as trainer_module

    train, val = ToyData(24, seed=1), ToyData(8, seed=2)
    cfg = TrainConfig(batch_size=4, frame_stride=3, lr=1e-2, progress=False,
                      stage_overrides={"policy": {"frame_stride": 1, "lr": 1e-3, "lr_schedule": "cosine"}})
    lrs: list[float] = []
    original = trainer_module.epoch_lr
    monkeypatch.setattr(trainer_module, "epoch_lr", lambda c, e, n: lrs.append(original(c, e, n)) or lrs[-1])
    torch.manual_seed(0)
    summary = fit(ToyModel(), toy_stages((2, 2, 1)), lambda stage: (train, val), cfg, tmp_path)
    assert [(r["stage"], r["train_samples"]) for r in summary["history"]] == [
        ("perception", 8), ("perception", 8), ("policy", 24), ("policy", 24), ("joint", 8)]
    assert lrs == pytest.approx([1e-2, 1e-2, 1e-3, 0.5e-3, 1e-2])


def test_a_last_batch_of_one_sample_is_dropped(tmp_path):
    # BatchNorm cannot train on one sample: 9 samples in batches of 4 train on 8
    train, val = _Recording(ToyData(9, seed=1)), ToyData(8, seed=2)
    cfg = TrainConfig(batch_size=4, progress=False)
    torch.manual_seed(0)
    fit(ToyModel(), toy_stages((1, 0, 0)), lambda stage: (train, val), cfg, tmp_path)
    assert len(train.seen) == 8 and len(set(train.seen)) == 8


def test_refuses_to_overwrite_a_run_and_checks_the_plan(tmp_path):
    run_toy(tmp_path, stop_after=1)
    with pytest.raises(CheckpointError, match="--resume"):
        run_toy(tmp_path)
    with pytest.raises(CheckpointError, match="stages"):
        run_toy(tmp_path, stages=toy_stages((1, 1, 1)), resume=True)


class _Evil:
    def __reduce__(self):
        return (os.system, ("echo pwned",))


def test_training_state_is_loaded_weights_only(tmp_path):
    bad = tmp_path / "checkpoints" / "last.pt"
    bad.parent.mkdir(parents=True)
    with bad.open("wb") as f:
        pickle.dump({"format": STATE_FORMAT, "x": _Evil()}, f, protocol=2)
    with pytest.raises(CheckpointError, match="cannot read"):
        load_train_state(bad)
    torch.save({"format": "something-else"}, bad)
    with pytest.raises(CheckpointError, match="not a stereonav training state"):
        load_train_state(bad)


def test_bf16_autocast_trains(tmp_path):
    summary, _ = run_toy(tmp_path, stages=toy_stages((3, 0, 0)), cfg=TrainConfig(batch_size=8, lr=1e-2,
                                                                                 progress=False, amp=True))
    train = [r["train_loss"] for r in summary["history"]]
    assert all(torch.isfinite(torch.tensor(train))) and train[-1] < train[0]


# ------------------------------------------------------------------ DistributedDataParallel on gloo


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _ddp_worker(rank: int, world: int, port: int, out: str) -> None:
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port), RANK=str(rank), WORLD_SIZE=str(world),
                      LOCAL_RANK=str(rank))
    torch.set_num_threads(1)
    from stereonav.train.distributed import cleanup, init_distributed

    info = init_distributed(device="cpu")
    torch.manual_seed(0)
    model = ToyModel(dropout=0.0)
    fit(model, toy_stages((2, 2, 1)), toy_datasets(), CFG, out, dist=info)
    torch.save(model.state_dict(), Path(out) / f"weights-rank{rank}.pt")
    cleanup(info)


def test_ddp_two_gloo_processes_match_one_process(tmp_path):
    """Two processes with half the batch each take the same steps as one process with the whole batch."""
    import torch.multiprocessing as mp

    mp.spawn(_ddp_worker, args=(2, _free_port(), str(tmp_path / "ddp")), nprocs=2, join=True)
    torch.manual_seed(0)
    single = ToyModel(dropout=0.0)
    fit(single, toy_stages((2, 2, 1)), toy_datasets(), CFG, tmp_path / "one")
    w0 = torch.load(tmp_path / "ddp/weights-rank0.pt", weights_only=True)
    w1 = torch.load(tmp_path / "ddp/weights-rank1.pt", weights_only=True)
    for k, v in single.state_dict().items():
        assert torch.equal(w0[k], w1[k]), f"ranks disagree on {k}"
        assert torch.allclose(w0[k], v, atol=1e-5), f"DDP differs from one process on {k}"
    ddp_lines = (tmp_path / "ddp/metrics.jsonl").read_text().splitlines()
    one_lines = (tmp_path / "one/metrics.jsonl").read_text().splitlines()
    assert len(ddp_lines) == len(one_lines) == 5  # rank 0 alone writes
    for a, b in zip(ddp_lines, one_lines):
        assert json.loads(a)["val_loss"] == pytest.approx(json.loads(b)["val_loss"], rel=1e-4)
