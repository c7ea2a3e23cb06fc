"""The twin the calibration commands run against (``calibration.interfaces.TwinFactory``): ``sslrl`` hands this to
``calibration.cli`` and ``calibration.intrinsics_cli``, which import nothing of the project's."""

from __future__ import annotations

import numpy as np

from sim_twin.arm import UArmTwin
from sim_twin.config import TwinConfig
from sim_twin.model import TAG_ID, TAG_OFFSET_MM
from sim_twin.realism import RealismConfig


def calibration_twin(fast_render: bool, realistic: bool, seed: int,
                     webcam: bool = False) -> tuple[UArmTwin, int, np.ndarray]:
    """A fresh twin (the realistic one with ``realistic``, its webcam profile with ``webcam`` too), its AprilTag id
    and the tag's offset (mm)."""
    realism = (RealismConfig.webcam() if webcam else RealismConfig()) if realistic else None
    twin = UArmTwin(config=TwinConfig(fast_render=fast_render, realism=realism), seed=seed)
    return twin, TAG_ID, np.asarray(TAG_OFFSET_MM, float)
