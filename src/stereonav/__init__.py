"""stereonav: learned PointNav from a stereo camera with auxiliary occupancy voxels (StereoNavNet).

``stereonav.Navigator`` (the deployment API, docs/deploy.md) is imported on first use, so that
``import stereonav`` stays light.
"""

from __future__ import annotations

from typing import Any

__version__ = "0.1.0"

_LAZY = {"Navigator": "stereonav.pipeline.navigator", "load_calibration": "stereonav.pipeline.calibration"}
"""Names the top package lends from the orchestration layer, imported when first asked for (by
name through importlib: the top package itself stays at the ground layer, tests/test_layering.py)."""


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'stereonav' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])
