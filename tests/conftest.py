"""Test-session set-up.

Importing triton (pulled in by ``torch._dynamo``, e.g. through transformers or torch.compile)
after Mesa's EGL has been loaded into the process segfaults on this machine kind; importing it
first is harmless. So the suite imports it up front when it is installed.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

try:  # noqa: SIM105
    import torch._dynamo  # noqa: F401
except Exception:  # pragma: no cover - torch without dynamo
    pass
