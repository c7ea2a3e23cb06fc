"""``--deterministic``: one seed, one run. Everything that draws random numbers or reorders float sums is fixed.

What a run's randomness comes from, and how it is pinned (CleanRL's ``torch_deterministic``, with the rest):

- generators: Python's ``random``, NumPy's global generator and torch's CPU and CUDA generators are seeded here;
  the workspace's own ``np.random.Generator``, the envs' generators and the agents' ``torch.Generator``s are
  seeded from the run's seed where they are made;
- float reductions: ``torch.use_deterministic_algorithms`` (an op without a deterministic kernel raises instead
  of running), cuDNN deterministic and not benchmarking, cuBLAS with a fixed workspace;
- threads: intra-op reductions split by thread count, so the count is fixed (``--threads``, else 1); a different
  count is a different (but again reproducible) run. OpenMP and MKL can also change a parallel region's thread
  count when dynamic adjustment is on (``OMP_DYNAMIC``, ``MKL_DYNAMIC``; libgomp's dynamic mode follows the load
  average): both are set false here for the processes this one starts (set them in the environment to cover
  this process, whose libraries read them when they start);
- why same-seed runs diverged once updates started (issue 29: cartpole 131 vs 157 at 6k): not reproduced here
  (the shared machine was too loaded to train two such runs). Every generator was already seeded, the async
  updater was not in use, and with one thread 20 pixel-SAC updates of two agents built apart (after different
  allocations) agree bit for bit; the runs used torch's default thread count, which is what remains and what
  this fixes;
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


def make_deterministic(seed: int, num_threads: int | None) -> int:
    """Pin the process for a reproducible run; returns the torch thread count used (``num_threads``, else 1)."""
    os.environ.setdefault("CUBLAS_WORKSPACE_CONFIG", CUBLAS_WORKSPACE)  # read when cuBLAS starts
    for name in ("MKL_DYNAMIC", "OMP_DYNAMIC"):  # no thread count lowered under load (child processes)
        os.environ.setdefault(name, "FALSE")
    torch.use_deterministic_algorithms(True)
    torch.backends.cudnn.deterministic = True
    torch.backends.cudnn.benchmark = False
    threads = num_threads or 1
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
