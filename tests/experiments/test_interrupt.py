"""SIGTERM of ``sslrl bench`` (``timeout``, Slurm, systemd; Ctrl-C takes the same path): running trainings checkpoint
and stop, nothing new starts, the hint is printed."""

from __future__ import annotations

import signal
import subprocess
import time

import pytest

from sslrl.experiments.runs import run_dir
from sslrl_core.checkpoint import latest_checkpoint, verify_checkpoint
from sslrl_core.logger import read_jsonl
from tests.experiments.helpers import ENV, TINY_AGENTS, TINY_SUITE, cli, wait_for, write_suite


@pytest.mark.slow
def test_sigterm_stops_a_grid_within_seconds(tmp_path):
    suite = write_suite(tmp_path / "tiny.yaml", {**TINY_SUITE, "train": {**TINY_SUITE["train"], "steps": 4000,
                                                                           "checkpoint_every": 100_000}})
    out = tmp_path / "grid"
    proc = subprocess.Popen(cli("bench", "--suite", str(suite), "--agents", ",".join(TINY_AGENTS), "--seeds", "2",
                                "--workers", "1", "--out", str(out), "--quiet"),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    first = run_dir(out, TINY_AGENTS[0], ENV, 0)
    try:
        wait_for(lambda: (first / "train.jsonl").exists() and read_jsonl(first / "train.jsonl"), 240,
                 "the first run's first episode", proc)
        proc.send_signal(signal.SIGTERM)  # to the parent only: the CLI forwards the stop to its workers
        stopped = time.monotonic()
        _, err = proc.communicate(timeout=120)
    finally:
        proc.kill()
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert time.monotonic() - stopped < 60, err
    assert "sslrl bench: stopped by SIGTERM; rerun the same command to resume" in err
    assert "leaked semaphore" not in err
    # the running training checkpointed at the end of its episode ...
    last = read_jsonl(first / "train.jsonl")[-1]["step"]
    assert verify_checkpoint(latest_checkpoint(first))["step"] == last
    # ... and none of the three queued runs started
    others = [run_dir(out, agent, ENV, seed) for agent in TINY_AGENTS for seed in (0, 1)][1:]
    assert not any((path / "config.yaml").exists() for path in others), err
