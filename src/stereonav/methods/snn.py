"""``snn``: StereoNavNet, the paper's method (StereoVoxelNet voxels → the voxel policy), modular training."""

from stereonav.constants import ACTION, GOAL, LEFT, RIGHT, VOXELS
from stereonav.geometry.grid import POLICY_GRID_SIZES
from stereonav.methods.registry import register
from stereonav.methods.spec import MethodSpec, ReportRow, RunSpec, StageSpec

SPEC = register(MethodSpec(
    name="snn",
    summary="StereoNavNet: StereoVoxelNet occupancy from the stereo pair → the voxel policy (the paper's method)",
    model="stereonav.policy.snn.modeling:SNNModel", config="stereonav.policy.snn.configuration:SNNConfig",
    # The paper's modular recipe (§IV-C): perception alone, the policy on ground-truth grids, then both.
    stages=(StageSpec("perception", ("perception_epochs",), (LEFT, RIGHT, VOXELS)),
            StageSpec("policy", ("policy_epochs",), (VOXELS, GOAL, ACTION)),
            StageSpec("joint", ("joint_epochs",), (LEFT, RIGHT, VOXELS, GOAL, ACTION))),
    unmodular_stages=("joint",),
    observes=(LEFT, RIGHT),
    bf16=True, grid_sizes=POLICY_GRID_SIZES, guide="snn", exportable=True, shipped="snn_cpu.pt",
    paper_label="SNN",
    rows=(ReportRow("snn", "SNN", "#d62728"),),
    runs=(RunSpec("snn", "snn", report_as="snn"), RunSpec("snn-no-modular", "snn", modular=False)),
))
