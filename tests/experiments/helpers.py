"""Shared pieces of the experiment tests: a tiny real training suite, a fake grid writer, condition waits."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import yaml

from sslrl.experiments.grid import MANIFEST
from sslrl.experiments.runs import RESULT, run_dir

ENV = "dmc:cartpole-swingup"
# 50 agent steps of 25-step cartpole episodes at 40 px with 32 px crops: a few seconds per run.
TINY_SUITE = {
    "name": "tiny",
    "envs": [ENV],
    "train": {"steps": 400, "seed_steps": 25, "image_size": 40, "fast_render": True, "eval_every": 200,
              "eval_episodes": 1, "checkpoint_every": 200, "env_kwargs": {"time_limit": 2}},
    "agent": {"batch_size": 8, "hidden_dim": 32, "rl_aug": {"out_size": 32, "magnitude": 40},
              "ssl_aug": {"out_size": 32, "magnitude": 40}},
}
TINY_AGENTS = ["drq", "curl"]


def write_suite(path: Path, data: dict = TINY_SUITE) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


def cli(*args: str) -> list[str]:
    """The experiments CLI in a fresh interpreter (the same functions `sslrl bench|report|search` call)."""
    return [sys.executable, "-m", "sslrl.experiments", *args]


def run_cli(*args: str, timeout: float = 300, env: dict | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(cli(*args), capture_output=True, text=True, timeout=timeout, env=env)


def wait_for(predicate: Callable[[], bool], timeout: float, what: str, proc: subprocess.Popen | None = None) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the process exited ({proc.returncode}) before {what}")
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def write_fake_run(out: Path, label: str, env: str, seed: int, score: float,
                   curve: list[tuple[int, float]] | None = None) -> Path:
    """A finished run as `sslrl bench` leaves it (result.json, eval.jsonl), for report tests."""
    path = run_dir(out, label, env, seed)
    path.mkdir(parents=True, exist_ok=True)
    (path / RESULT).write_text(json.dumps({"env": env, "agent": label, "label": label, "seed": seed,
                                           "score": score, "returns": [score]}))
    curve = curve or [(100, score / 2), (200, score)]
    (path / "eval.jsonl").write_text("".join(json.dumps({"step": s, "mean_return": r}) + "\n" for s, r in curve))
    return path


def write_fake_manifest(out: Path, agents: list[str], envs: list[str]) -> None:
    (out / MANIFEST).write_text(json.dumps({"suite": "fake", "agents": agents, "envs": envs, "seeds": []}))
