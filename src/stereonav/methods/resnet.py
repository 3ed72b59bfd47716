"""``resnet`` (the paper's RN): an ImageNet ResNet-18 on the left image, then the shared policy."""

from stereonav.constants import ACTION, GOAL, LEFT
from stereonav.methods.registry import register
from stereonav.methods.spec import MethodSpec, ReportRow, RunSpec, StageSpec

SPEC = register(MethodSpec(
    name="resnet",
    summary="ResNet-18 features of the left image → policy (the paper's RN baseline)",
    model="stereonav.policy.resnet.modeling:ResNetModel", config="stereonav.policy.resnet.configuration:ResNetConfig",
    stages=(StageSpec("policy", ("policy_epochs",), (LEFT, GOAL, ACTION)),),
    observes=(LEFT,),
    bf16=True, pretrained=True, exportable=True,
    paper_label="RN",
    rows=(ReportRow("resnet", "RN", "#1f77b4"),),
    runs=(RunSpec("resnet", "resnet", report_as="resnet"),),
))
