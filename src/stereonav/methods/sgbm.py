"""``sgbm``: OpenCV SGBM's stereo voxels (no learning) under the shared voxel policy."""

from stereonav.constants import ACTION, GOAL, LEFT, RIGHT
from stereonav.methods.registry import register
from stereonav.methods.spec import MethodSpec, ReportRow, RunSpec, StageSpec

SPEC = register(MethodSpec(
    name="sgbm",
    summary="OpenCV SGBM voxels from the stereo pair → the voxel policy (classical stereo, learned policy)",
    model="stereonav.policy.sgbm.modeling:SGBMModel", config="stereonav.policy.sgbm.configuration:SGBMConfig",
    stages=(StageSpec("policy", ("policy_epochs",), (LEFT, RIGHT, GOAL, ACTION)),),
    observes=(LEFT, RIGHT),
    guide="sgbm", seeded=True,
    rows=(ReportRow("sgbm", "SGBM", "#8c564b"),),
    runs=(RunSpec("sgbm", "sgbm", report_as="sgbm"),),
))
