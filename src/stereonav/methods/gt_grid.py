"""``gt-grid``: the voxel policy on ground-truth grids, the perception upper bound (simulation only)."""

from stereonav.constants import ACTION, GOAL, VOXELS
from stereonav.geometry.grid import POLICY_GRID_SIZES
from stereonav.methods.registry import register
from stereonav.methods.spec import MethodSpec, ReportRow, RunSpec, StageSpec

SPEC = register(MethodSpec(
    name="gt-grid",
    summary="the voxel policy on ground-truth occupancy: the upper bound on perception (reads ground truth)",
    model="stereonav.policy.gt_grid.modeling:GTGridModel", config="stereonav.policy.gt_grid.configuration:GTGridConfig",
    stages=(StageSpec("policy", ("policy_epochs",), (VOXELS, GOAL, ACTION)),),
    observes=(VOXELS,),
    grid_sizes=POLICY_GRID_SIZES, ground_truth_grid=True, guide="gt", exportable=True, shipped="gt_grid_cpu.pt",
    seeded=True,
    paper_label="GT",
    rows=(ReportRow("gt-grid", "GT", "#7f7f7f", reference=True),),
    runs=(RunSpec("gt-grid", "gt-grid", report_as="gt-grid"),
          RunSpec("gt-grid-16", "gt-grid", grid_n=16),
          RunSpec("gt-grid-4", "gt-grid", grid_n=4),
          RunSpec("gt-grid-paper-recipe", "gt-grid", recipe="paper")),
))
