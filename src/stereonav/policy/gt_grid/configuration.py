"""Configuration of the GT-Grid upper bound."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from stereonav.policy.configuration import PolicyConfig


@dataclass
class GTGridConfig(PolicyConfig):
    method: ClassVar[str] = "gt-grid"
    stages: ClassVar[tuple[str, ...]] = ("policy",)
