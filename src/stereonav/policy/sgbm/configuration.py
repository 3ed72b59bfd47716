"""Configuration of the classical SGBM baseline."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from stereonav.perception.sgbm import SGBMParams
from stereonav.policy.configuration import PolicyConfig


@dataclass
class SGBMConfig(PolicyConfig):
    method: ClassVar[str] = "sgbm"
    stages: ClassVar[tuple[str, ...]] = ("policy",)

    num_disparities: int | None = None
    """None = enough to see down to 0.3 m with this camera (80 at 336×188)."""
    block_size: int = 5
    sgbm_mode: str = "sgbm_3way"

    def sgbm_params(self) -> SGBMParams:
        if self.num_disparities is None:
            return SGBMParams.for_camera(self.camera, block_size=self.block_size, mode=self.sgbm_mode)
        return SGBMParams(num_disparities=self.num_disparities, block_size=self.block_size, mode=self.sgbm_mode)
