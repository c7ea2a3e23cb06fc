"""One run of a grid: its identity, its directory, and the function a worker executes for it.

A run is (env, agent, seed) with fully resolved train and agent configurations. It lives in
``<out>/<agent>/<env>/seed<k>/``; ``result.json`` is written last, atomically, so a run is complete exactly
when that file exists. A directory with a checkpoint but no result is resumed; one with neither is a run
that died before its first checkpoint and starts over.
"""

from __future__ import annotations

import contextlib
import fcntl
import importlib
import json
import os
import shutil
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

RESULT = "result.json"
LOCK = ".lock"
DEFAULT_RUNNER = "sslrl.experiments.runs:train_run"
# Train fields that change how a run executes but not what it computes: a resume may differ in them.
EXECUTION_ONLY = ("device", "num_threads")
# What the Workspace writes before its first checkpoint; removed when such a run starts over.
_WORKSPACE_FILES = ("config.yaml", "train.jsonl", "eval.jsonl", "replay.npz", "checkpoint.pt", "tb", "ckpt")


@dataclass(frozen=True)
class RunSpec:
    env: str
    agent: str
    """Preset name or YAML path, as given (the agent's label names the directory)."""
    label: str
    seed: int
    out_dir: str
    train: dict[str, Any]
    """Complete TrainConfig as a dict (env and seed included)."""
    agent_config: dict[str, Any]
    """Complete AgentConfig as a dict (preset and overrides resolved in the planning process)."""
    keep_replay: bool = False

    @property
    def key(self) -> tuple[str, str, int]:
        return (self.label, self.env, self.seed)

    def describe(self) -> str:
        return f"{self.label} {self.env} seed {self.seed}"


def env_dirname(env: str) -> str:
    """``dmc:cheetah-run`` -> ``dmc_cheetah-run``: no colons in paths (they break scp, rsync and Windows)."""
    return env.replace(":", "_")


def run_dir(out: Path, label: str, env: str, seed: int) -> Path:
    return Path(out) / label / env_dirname(env) / f"seed{seed}"


def read_result(out_dir: str | Path) -> dict[str, Any] | None:
    path = Path(out_dir) / RESULT
    if not path.is_file():
        return None
    return json.loads(path.read_text())


def write_json_atomic(path: Path, data: Any) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    os.replace(tmp, path)


def config_conflicts(spec: RunSpec) -> list[str]:
    """Differences between the spec and the configuration a previous attempt saved in the run directory."""
    path = Path(spec.out_dir) / "config.yaml"
    if not path.is_file():
        return []
    saved = yaml.safe_load(path.read_text()) or {}
    diffs = []
    for section, mine in (("train", spec.train), ("agent", spec.agent_config)):
        theirs = saved.get(section, {})
        for key in sorted(set(mine) | set(theirs)):
            if section == "train" and key in EXECUTION_ONLY:
                continue
            if theirs.get(key) != mine.get(key):
                diffs.append(f"{section}.{key}: {theirs.get(key)!r} -> {mine.get(key)!r}")
    return diffs


def resolve_runner(path: str) -> Callable[[RunSpec], dict[str, Any]]:
    """``module:function`` -> the function; the string travels to workers instead of a pickled callable."""
    module_name, sep, fn_name = path.partition(":")
    if not sep:
        raise ValueError(f"runner {path!r} must be MODULE:FUNCTION")
    try:
        fn = getattr(importlib.import_module(module_name), fn_name)
    except (ImportError, AttributeError) as exc:
        raise ValueError(f"cannot load runner {path!r}: {exc}") from exc
    return fn


@contextlib.contextmanager
def run_lock(out: Path) -> Iterator[None]:
    """Hold an exclusive lock on the run directory: two grids on one output never train the same run at
    once. The kernel drops the lock when the holder dies, even by SIGKILL."""
    out.mkdir(parents=True, exist_ok=True)
    with open(out / LOCK, "a+") as fh:
        try:
            fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RuntimeError(f"{out} is being trained by another process; wait for it or stop it") from None
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def execute(runner: str, spec: RunSpec) -> dict[str, Any]:
    """Worker entry point: run (or resume) one run and write its result.json; a finished run is not redone."""
    from sslrl_core.workspace import stop_requested

    if stop_requested():  # this worker was asked to stop: a queued run does not start
        raise KeyboardInterrupt(f"{spec.describe()}: not started, the grid is stopping")
    out = Path(spec.out_dir)
    with run_lock(out):
        done = read_result(out)
        if done is not None:  # e.g. resubmitted after the driver died between the write and the report
            return done
        return _execute_locked(runner, spec, out)


def _execute_locked(runner: str, spec: RunSpec, out: Path) -> dict[str, Any]:
    fn = resolve_runner(runner)
    t0 = time.time()
    outcome = fn(spec)
    returns = [float(r) for r in outcome["returns"]]
    result = {"env": spec.env, "agent": spec.agent, "label": spec.label, "seed": spec.seed,
              "score": float(np.mean(returns)), **outcome, "returns": returns, "wall_s": time.time() - t0}
    write_json_atomic(out / RESULT, result)
    if not spec.keep_replay:  # only a resume needs the buffer, and a grid of them fills a disk
        from sslrl_core.checkpoint import REPLAY, drop_file

        drop_file(out, REPLAY)
    return result


def train_run(spec: RunSpec) -> dict[str, Any]:
    """The default runner: one Workspace training run, resumed from its checkpoint when there is one."""
    from sslrl.envs import env_factory
    from sslrl_core.checkpoint import has_checkpoint
    from sslrl_core.config import AgentConfig, TrainConfig, from_dict, validate_agent_config
    from sslrl_core.workspace import Workspace

    train_cfg = from_dict(TrainConfig, dict(spec.train), "train")
    agent_cfg = from_dict(AgentConfig, dict(spec.agent_config), "agent")
    validate_agent_config(agent_cfg)
    out = Path(spec.out_dir)
    resume = has_checkpoint(out)
    if not resume:
        clear_stale(out)
    summary = Workspace(train_cfg, agent_cfg, env_factory(train_cfg), out, resume=resume, progress=False,
                        graceful_stop=True).train()
    final = summary["final_eval"]
    if final is None:
        raise RuntimeError(f"{spec.describe()}: training ended without an evaluation")
    return {"returns": final["returns"], "step": final["step"], "env_steps": summary["env_steps"],
            "episodes": summary["episodes"], "resumed": resume}


def clear_stale(out: Path) -> None:
    """Remove what a run wrote before its first checkpoint: it cannot be continued, and a fresh start
    would append to its logs."""
    for name in _WORKSPACE_FILES:
        path = out / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.exists() or path.is_symlink():
            path.unlink()
