"""``--deterministic``: one seed, one run. Everything that draws random numbers or reorders float sums is fixed.

What a run's randomness comes from, and how it is pinned (CleanRL's ``torch_deterministic``, with the rest):

- generators: Python's ``random``, NumPy's global generator and torch's CPU and CUDA generators are seeded here;
  the workspace's own ``np.random.Generator``, the envs' generators and the agents' ``torch.Generator``s are
  seeded from the run's seed where they are made;
- float reductions: ``torch.use_deterministic_algorithms`` (an op without a deterministic kernel raises instead
  of running), cuDNN deterministic and not benchmarking, cuBLAS with a fixed workspace;
- threads: intra-op reductions split by thread count, so the count is fixed (``--threads``, else 1); a different
  count is a different (but again reproducible) run;
- the asynchronous updater (``--mode async``) runs updates as fast as another process allows, so which policy acts
  at which step depends on timing: it is refused under ``--deterministic``.
"""

from __future__ import annotations

import os
import random

import numpy as np
import torch

CUBLAS_WORKSPACE = ":4096:8"
"""cuBLAS's deterministic workspace setting (needed for deterministic CUDA matmuls since CUDA 10.2)."""


def make_deterministic(seed: int, num_threads: int) -> int:
    """Pin the process for a reproducible run; returns the torch thread count used (``num_threads``, else 1)."""
    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", CUBLAS_WORKSPACE)  # read when cuBLAS starts
    torch.use_deterministic_algorithms(True)
    torch.backends.cudnn.deterministic = True
    torch.backends.cudnn.benchmark = False
    threads = num_threads if num_threads > 0 else 1
    torch.set_num_threads(threads)
    seed_everything(seed)
    return threads


def seed_everything(seed: int) -> None:
    """Seed the process-wide generators (Python, NumPy's global one, torch CPU and every CUDA device)."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)
    if torch.cuda.is_available():
        torch.cuda.manual_seed_all(seed)
