"""``planner``: the classical reference (no learning) on one voxel source, reported as ``planner-<source>``."""

from stereonav.constants import PLANNER_PERCEPTIONS
from stereonav.methods.registry import register
from stereonav.methods.spec import MethodSpec, ReportRow, RunSpec

SPEC = register(MethodSpec(
    name="planner",
    summary="odometry-fused voxel map → A* → safe-arc follower, on ground-truth, SGBM or SNN voxels (--perception)",
    agent="stereonav.pipeline.agents:make_planner_eval_agent",
    perceptions=PLANNER_PERCEPTIONS,
    rows=(ReportRow("planner-gt", "Planner (GT)", "#2ca02c", reference=True),
          ReportRow("planner-sgbm", "Planner (SGBM)", "#98df8a"),
          ReportRow("planner-snn", "Planner (SNN)", "#ff9896")),
    runs=(RunSpec("planner-gt", "planner", report_as="planner-gt", perception="gt", trained=False),
          RunSpec("planner-sgbm", "planner", report_as="planner-sgbm", perception="sgbm", trained=False),
          RunSpec("planner-snn", "planner", report_as="planner-snn", perception="snn", checkpoint_from="snn",
                  trained=False)),
))
