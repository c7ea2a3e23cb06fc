"""Runners that stand in for training, plugged through the same grid path (``--runner``).

``quadratic_run`` scores a particle by a quadratic with a known maximum (at ``TARGET``). Through
environment variables it appends every evaluated run directory to a log (to count evaluations across
processes) and can block before the N-th evaluation until a gate file appears, so a test can kill a search
at a known point.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

from sslrl.experiments.runs import RunSpec

LOG = "SSLRL_SYNTH_LOG"
BLOCK_AFTER = "SSLRL_SYNTH_BLOCK_AFTER"
GATE = "SSLRL_SYNTH_GATE"
TARGET_M = (100, 92)
TARGET_W = (1.0, -1.0, 0.5, 2.0, -2.0, 0.0)  # log10 weights of the v2/v3 space


def objective(m1: float, m2: float, weights: list[float]) -> float:
    return 100.0 - ((m1 - TARGET_M[0]) / 8) ** 2 - ((m2 - TARGET_M[1]) / 8) ** 2 - sum(
        (w - t) ** 2 for w, t in zip(weights, TARGET_W, strict=True))


def _calls(log: Path) -> int:
    return len(log.read_text().splitlines()) if log.is_file() else 0


def quadratic_run(spec: RunSpec) -> dict:
    log = Path(os.environ[LOG]) if LOG in os.environ else None
    if log is not None and BLOCK_AFTER in os.environ and _calls(log) >= int(os.environ[BLOCK_AFTER]):
        gate = Path(os.environ[GATE])
        deadline = time.monotonic() + 120
        while not gate.exists():  # the test kills us here; the gate is a bound, not a signal
            if time.monotonic() > deadline:
                raise TimeoutError(f"gate {gate} never opened")
            time.sleep(0.05)
    agent = spec.agent_config
    score = objective(agent["rl_aug"]["magnitude"], agent["ssl_aug"]["magnitude"],
                      [loss["weight"] for loss in agent["ssl"]])
    if log is not None:
        with open(log, "a") as fh:
            fh.write(spec.out_dir + "\n")
    return {"returns": [score + 0.1 * spec.seed, score - 0.1 * spec.seed], "batch_size": agent["batch_size"],
            "image_size": spec.train["image_size"]}


def flaky_run(spec: RunSpec) -> dict:
    """Seed 0 fails on its first attempt only; seed 1 always fails; other seeds succeed."""
    marker = Path(spec.out_dir) / "attempted"
    first = not marker.exists()
    marker.parent.mkdir(parents=True, exist_ok=True)
    marker.touch()
    if spec.seed == 1 or (spec.seed == 0 and first):
        raise RuntimeError(f"synthetic failure of seed {spec.seed}")
    return {"returns": [float(spec.seed)]}
