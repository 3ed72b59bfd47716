"""``expert``: the privileged demonstrator (A* on the scene's map + path follower); SR 1.00 by design."""

from stereonav.methods.registry import register
from stereonav.methods.spec import MethodSpec, ReportRow

SPEC = register(MethodSpec(
    name="expert",
    summary="the privileged expert that collects the demonstrations (reads the scene's map and the true pose)",
    agent="stereonav.expert.agent:make_eval_agent",
    rows=(ReportRow("expert", "Expert", "#bcbd22", reference=True),),
))
