"""Data-efficient Rainbow (discrete actions, Atari) with weighted SSL losses: Algorithm 2 of the paper."""

from __future__ import annotations

from sslrl_core.rainbow.agent import RainbowAgent
from sslrl_core.rainbow.augment import CropPadCrop
from sslrl_core.rainbow.distributional import make_support, project_distribution
from sslrl_core.rainbow.networks import DataEfficientEncoder, DuelingC51Head, NoisyLinear, RainbowNetwork
from sslrl_core.rainbow.replay import PrioritizedFrameReplay, RainbowBatch
from sslrl_core.rainbow.segment_tree import SumTree

__all__ = ["CropPadCrop", "DataEfficientEncoder", "DuelingC51Head", "NoisyLinear", "PrioritizedFrameReplay",
           "RainbowAgent", "RainbowBatch", "RainbowNetwork", "SumTree", "make_support", "project_distribution"]
