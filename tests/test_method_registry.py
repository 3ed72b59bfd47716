"""The method registry: every list of methods derives from it, and a new method is one module + one registration.

The toy method below lives only in this file (its config, its network, its spec); registering it
is all it takes for ``stereonav train`` and ``stereonav eval`` to accept it, for the training plan,
the agent factory and the report to know it.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import ClassVar

import pytest

from stereonav import constants as K
from stereonav.methods import (
    MethodSpec,
    ReportRow,
    RunSpec,
    StageSpec,
    all_methods,
    get_method,
    learned_methods,
    method_names,
    registered,
    reproduction_runs,
)
from stereonav.policy.gt_grid.configuration import GTGridConfig
from stereonav.policy.gt_grid.modeling import GTGridModel


@dataclass
class ToyConfig(GTGridConfig):
    method: ClassVar[str] = "toy-grid"


class ToyModel(GTGridModel):
    """The ground-truth-grid policy under another name: the registry, not the network, is under test."""


TOY = MethodSpec(
    name="toy-grid",
    summary="a toy method registered by a test",
    model=f"{__name__}:ToyModel",
    config=f"{__name__}:ToyConfig",
    stages=(StageSpec("policy", ("policy_epochs",), (K.VOXELS, K.GOAL, K.ACTION)),),
    observes=(K.VOXELS,),
    ground_truth_grid=True,
    rows=(ReportRow("toy-grid", "Toy", "#000000", reference=True),),
    runs=(RunSpec("toy-grid", "toy-grid", report_as="toy-grid"),),
)


def test_builtin_methods_describe_themselves():
    assert method_names() == ("resnet", "mono-depth", "stereo-depth", "sgbm", "snn", "gt-grid", "planner", "expert")
    assert learned_methods() == ("resnet", "mono-depth", "stereo-depth", "sgbm", "snn", "gt-grid")
    snn = get_method("snn")
    assert snn.stage_names == ("perception", "policy", "joint") and snn.unmodular_stages == ("joint",)
    assert snn.keys() == (K.LEFT, K.RIGHT, K.VOXELS, K.GOAL, K.ACTION)
    assert get_method("stereo-depth").stage("depth").epochs == ("stereo_depth_epochs", "depth_epochs")
    assert not get_method("planner").learned and get_method("planner").perceptions == ("gt", "sgbm", "snn")
    names = [r.name for r in reproduction_runs()]
    assert len(names) == len(set(names))
    for spec in all_methods():  # each config class says it belongs to its method
        if spec.learned:
            from stereonav.policy import config_class

            assert config_class(spec.name).method == spec.name
            assert tuple(config_class(spec.name).stages) == spec.stage_names


def test_a_name_registers_once_and_unknown_names_are_refused():
    with pytest.raises(ValueError, match="already registered"):
        with registered(get_method("snn")):
            pass
    with pytest.raises(ValueError, match="unknown method 'nope'"):
        get_method("nope")
    with pytest.raises(ValueError, match="neither a model nor an agent"):
        with registered(MethodSpec(name="empty", summary="")):
            pass


def test_the_plan_derives_from_the_spec():
    from stereonav.configs import TrainConfig
    from stereonav.train.stages import plan_stages

    plan = plan_stages("stereo-depth", TrainConfig(depth_epochs=3, stereo_depth_epochs=None, policy_epochs=2))
    assert [(s.name, s.epochs) for s in plan] == [("depth", 3), ("policy", 2)]
    plan = plan_stages("stereo-depth", TrainConfig(depth_epochs=3, stereo_depth_epochs=1, policy_epochs=2))
    assert [(s.name, s.epochs) for s in plan] == [("depth", 1), ("policy", 2)]
    assert [s.name for s in plan_stages("snn", TrainConfig(joint_epochs=1), modular=False)] == ["joint"]
    with pytest.raises(ValueError, match="no voxel grid"):
        plan_stages("resnet", TrainConfig(), grid_n=16)
    with pytest.raises(ValueError, match="one recipe"):
        plan_stages("gt-grid", TrainConfig(), modular=False)
    with pytest.raises(ValueError, match="cannot train method 'planner'"):
        plan_stages("planner", TrainConfig())


def test_a_toy_method_trains_and_evaluates_through_the_command_line(tmp_path):
    """collect-free: the synthetic dataset of the tests, then ``train`` and ``eval`` by name."""
    import torch

    from stereonav.cli.main import main
    from stereonav.evaluation.report import method_label, order_methods
    from stereonav.geometry.camera import CameraSpec
    from stereonav.policy.checkpoint import load_checkpoint
    from synthetic_dataset import write_synthetic_dataset

    torch.set_num_threads(1)
    data = write_synthetic_dataset(tmp_path / "data", episodes_per_scene=2, frames=3, camera=CameraSpec(96, 54))
    with registered(TOY):
        assert "toy-grid" in learned_methods()
        assert "toy-grid" in [r.name for r in reproduction_runs()]
        assert method_label("toy-grid") == "Toy" and order_methods(["toy-grid", "snn"]) == ["snn", "toy-grid"]
        out = tmp_path / "train"
        assert main(["train", "--method", "toy-grid", "--data", str(data), "--preset", "smoke", "--out", str(out),
                     "--no-progress", "--model-option", "guidance=none", "--epochs", "policy=1"]) == 0
        model, config, _ = load_checkpoint(out / "model.pt", expected_method="toy-grid")
        assert isinstance(model, ToyModel) and config.method == "toy-grid"
        # the ground-truth-grid recipe reached it through ground_truth_grid=True, as it reaches gt-grid
        assert json.loads((out / "config.json").read_text())["preset"]["train"]["batch_size"] > 0
        ev = tmp_path / "eval"
        assert main(["eval", "--method", "toy-grid", "--checkpoint", str(out / "model.pt"), "--scenes", "apartment_0",
                     "--episodes-per-scene", "1", "--max-steps", "3", "--out", str(ev), "--no-progress"]) == 0
        summary = json.loads((ev / "summary.json").read_text())
        assert summary["method"] == "toy-grid" and summary["resolution"] == [96, 54]
    assert "toy-grid" not in learned_methods()
