"""``mono-depth`` (the paper's DA): a monocular depth network fitted to depth, then the policy on its depth."""

from stereonav.constants import ACTION, DEPTH, GOAL, LEFT
from stereonav.methods.registry import register
from stereonav.methods.spec import MethodSpec, ReportRow, RunSpec, StageSpec

SPEC = register(MethodSpec(
    name="mono-depth",
    summary="monocular depth (Depth Anything's design) → policy (the paper's DA baseline)",
    model="stereonav.policy.depth.modeling:MonoDepthModel", config="stereonav.policy.depth.configuration:MonoDepthConfig",
    stages=(StageSpec("depth", ("depth_epochs",), (LEFT, DEPTH)),
            StageSpec("policy", ("policy_epochs",), (LEFT, GOAL, ACTION))),
    observes=(LEFT,),
    bf16=True, pretrained=True, exportable=True, guide="depth",
    paper_label="DA",
    rows=(ReportRow("mono-depth", "DA", "#ff7f0e"),),
    runs=(RunSpec("mono-depth", "mono-depth", report_as="mono-depth"),),
))
