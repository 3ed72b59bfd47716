"""The methods, each described by one :class:`MethodSpec` (its own module here) and registered once.

>>> from stereonav.methods import get_method
>>> get_method("snn").stage_names
('perception', 'policy', 'joint')

Adding a method: a module beside these that builds its ``SPEC`` and calls :func:`register`, and
its name in :data:`BUILTIN` (``docs/architecture.md`` has a worked example).
"""

from __future__ import annotations

import importlib

from stereonav.methods.registry import (
    all_methods,
    get_method,
    learned_methods,
    method_names,
    register,
    registered,
    report_rows,
    reproduction_runs,
    unregister,
)
from stereonav.methods.spec import STAGE_NAMES, MethodSpec, ReportRow, RunSpec, StageSpec, resolve

BUILTIN = ("resnet", "mono_depth", "stereo_depth", "sgbm", "snn", "gt_grid", "planner", "expert")
"""The built-in methods' modules, in the order the tables show them (the paper's RN, DA, MS, then
SGBM, SNN; the privileged references last)."""

for _module in BUILTIN:
    importlib.import_module(f"stereonav.methods.{_module}")

__all__ = [
    "BUILTIN", "STAGE_NAMES", "MethodSpec", "ReportRow", "RunSpec", "StageSpec", "all_methods", "get_method",
    "learned_methods", "method_names", "register", "registered", "report_rows", "reproduction_runs", "resolve",
    "unregister",
]
