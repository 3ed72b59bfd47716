"""Test-session set-up.

Importing triton (pulled in by ``torch._dynamo``, e.g. through transformers or torch.compile)
after Mesa's EGL has been loaded into the process segfaults on this machine kind; importing it
first is harmless. So the suite imports it up front when it is installed.
"""

import os

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

try:  # noqa: SIM105
    import torch._dynamo  # noqa: F401
except Exception:  # pragma: no cover - torch without dynamo
    pass


@pytest.fixture
def one_thread():
    """One intra-op thread for the test: on the shared 2-core machine two OpenMP threads stall each
    other (5-10× slower)."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)
