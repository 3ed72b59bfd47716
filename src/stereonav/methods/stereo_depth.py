"""``stereo-depth`` (the paper's MS): a stereo disparity network fitted to depth, then the policy on its depth."""

from stereonav.constants import ACTION, DEPTH, GOAL, LEFT, RIGHT
from stereonav.methods.registry import register
from stereonav.methods.spec import MethodSpec, ReportRow, RunSpec, StageSpec

SPEC = register(MethodSpec(
    name="stereo-depth",
    summary="stereo depth (MobileStereoNet's design) → policy (the paper's MS baseline)",
    model="stereonav.policy.depth.modeling:StereoDepthModel", config="stereonav.policy.depth.configuration:StereoDepthConfig",
    stages=(StageSpec("depth", ("stereo_depth_epochs", "depth_epochs"), (LEFT, RIGHT, DEPTH)),
            StageSpec("policy", ("policy_epochs",), (LEFT, RIGHT, GOAL, ACTION))),
    observes=(LEFT, RIGHT),
    bf16=True, pretrained=True, exportable=True, guide="depth",
    paper_label="MS",
    rows=(ReportRow("stereo-depth", "MS", "#9467bd"),),
    runs=(RunSpec("stereo-depth", "stereo-depth", report_as="stereo-depth"),),
))
