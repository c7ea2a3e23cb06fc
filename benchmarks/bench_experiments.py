"""Benchmark of the experiment machinery; prints one JSON object. Every figure is measured in this run.

- scheduling overhead per run of each backend (inline, local process pool, optionally a local Ray instance)
  on runs that do no work, so the figure is what the grid adds on top of training;
- the statistics of one paper-sized table (29 agents x 6 tasks x 10 seeds): IQM, std, Relative Score, and
  the bootstrap interval of every cell.

Usage: python benchmarks/bench_experiments.py [--runs 32] [--workers 2] [--ray]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np

from sslrl.experiments.backends import InlineBackend, LocalBackend
from sslrl.experiments.grid import plan_grid, run_grid
from sslrl.experiments.runs import RunSpec
from sslrl.experiments.stats import bootstrap_ci, iqm, relative_scores, seed_std
from sslrl.experiments.suites import Suite


def noop_run(spec: RunSpec) -> dict:
    """A run that returns at once (importable by spawned workers: this script's directory is on their path)."""
    return {"returns": [float(spec.seed)]}


def scheduling(backend_factory, runs: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        specs = plan_grid(Suite(name="noop", envs=["dmc:cartpole-swingup"]), ["drq"], list(range(runs)), Path(tmp))
        t0 = time.perf_counter()
        with backend_factory() as backend:
            started = time.perf_counter()
            report = run_grid(specs, backend, runner="bench_experiments:noop_run", progress=False)
        total = time.perf_counter() - t0
    assert not report.failed
    return {"startup_s": round(started - t0, 3), "total_s": round(total, 3),
            "per_run_ms": round(1000 * (total - (started - t0)) / runs, 2)}


def statistics(agents: int = 29, envs: int = 6, seeds: int = 10) -> dict:
    rng = np.random.default_rng(0)
    scores = rng.uniform(0, 1000, size=(agents, envs, seeds))
    t0 = time.perf_counter()
    iqms = {f"a{i}": {f"e{j}": float(iqm(scores[i, j])) for j in range(envs)} for i in range(agents)}
    _ = [seed_std(scores[i, j]) for i in range(agents) for j in range(envs)]
    relative_scores(iqms)
    t1 = time.perf_counter()
    _ = [bootstrap_ci(scores[i, j], n_resamples=2000) for i in range(agents) for j in range(envs)]
    t2 = time.perf_counter()
    return {"table_ms": round(1000 * (t1 - t0), 2), "bootstrap_all_cells_s": round(t2 - t1, 3)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=32)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--ray", action="store_true", help="also time a local Ray instance")
    args = parser.parse_args()
    out = {"runs": args.runs, "workers": args.workers,
           "inline": scheduling(InlineBackend, args.runs),
           "local_pool": scheduling(lambda: LocalBackend(args.workers), args.runs)}
    if args.ray:
        from sslrl.experiments.backends import RayBackend

        out["ray_local"] = scheduling(lambda: RayBackend(num_cpus=args.workers), args.runs)
    out["statistics"] = statistics()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
