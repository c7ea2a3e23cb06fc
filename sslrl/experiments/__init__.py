"""Experiments at scale: grids of seeds x environments x agents, the paper's statistics, tables and plots,
and the ELo search, on a local process pool or on Ray.

- ``suites``: which envs and training protocol a grid shares (``config/suites/``).
- ``runs``: one run's identity, directory and worker entry point; ``grid``: plan, run, resume, retry.
- ``backends``: inline, local process pool, Ray.
- ``stats``, ``results``, ``tables``, ``plots``, ``report``: from a grid directory to the paper's tables.
- ``search_space``, ``search``: the ELo particle swarm search.

Names are imported on first use: every pool worker imports this package, and nevergrad, scipy and
matplotlib would add seconds to each worker's start for nothing.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "InlineBackend": "backends", "LocalBackend": "backends", "RayBackend": "backends", "make_backend": "backends",
    "GridReport": "grid", "plan_grid": "grid", "run_grid": "grid",
    "GridResults": "results", "load_grid": "results",
    "RunSpec": "runs",
    "SearchConfig": "search", "Swarm": "search", "run_search": "search",
    "VARIANTS": "search_space", "SearchSpace": "search_space", "initial_positions": "search_space",
    "bootstrap_ci": "stats", "iqm": "stats", "relative_scores": "stats", "seed_std": "stats",
    "Suite": "suites", "load_suite": "suites",
    "write_report": "report",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
