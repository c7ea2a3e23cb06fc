"""A training run read back from its directory: its configuration, its agent and its environment's spec.

What a ``Workspace`` leaves in ``--out DIR``: ``config.yaml`` (the train and agent configuration, and since this
module the spec of the env it trained on), ``ckpt/latest/`` (the newest complete checkpoint: ``checkpoint.pt``
with the agent's state, the counters and the configuration once more, and ``replay.npz``), and in runs older than
the checkpoint manifests a plain ``checkpoint.pt`` at the top. ``load_run`` reads all of it in one place for the
tools that use a finished or running run (``sslrl video``, ``sslrl analysis metrics``); resume reads the same
checkpoint files through ``checkpoint_files``.

The core builds no environment (it imports neither MuJoCo nor ROS): ``Run.env`` says which env the run used, and
``sslrl.envs.env_factory(run.train)`` builds it.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import yaml

from sslrl_core.checkpoint import (
    CKPT_DIR,
    MANIFEST,
    REPLAY,
    STATE,
    latest_checkpoint,
    legacy_checkpoint,
    read_state,
    verify_checkpoint,
)
from sslrl_core.config import AgentConfig, ConfigError, TrainConfig, from_dict, saved_train_fields
from sslrl_core.errors import CheckpointError
from sslrl_core.protocols import Agent

CONFIG = "config.yaml"
"""The run's configuration file, written once when the run starts."""


@dataclass(frozen=True)
class EnvSpec:
    """The environment a run trained on. A size left ``None`` is the env family's own default: runs written
    before the spec was recorded (``config.yaml``'s ``env`` section) know only what their options said."""

    name: str
    image_size: int | None
    frame_stack: int | None
    action_repeat: int | None
    obs_shape: tuple[int, ...] | None = None
    """(C, H, W) of a stacked observation."""
    action_space: dict[str, Any] | None = None
    """``{"kind": "box", "shape": [n]}`` ([-1, 1]^n) or ``{"kind": "discrete", "n": n}``."""

    def observation_space(self) -> gym.spaces.Box | None:
        return None if self.obs_shape is None else gym.spaces.Box(0, 255, tuple(self.obs_shape), np.uint8)

    def actions(self) -> gym.Space | None:
        space = self.action_space
        if space is None:
            return None
        if space["kind"] == "discrete":
            return gym.spaces.Discrete(int(space["n"]))
        return gym.spaces.Box(-1.0, 1.0, tuple(int(v) for v in space["shape"]), np.float32)


def env_spec_record(env: gym.Env, name: str) -> dict[str, Any]:
    """The ``env`` section of ``config.yaml``: what the workspace's env turned out to be (family defaults resolved)."""
    space = env.action_space
    if isinstance(space, gym.spaces.Discrete):
        action = {"kind": "discrete", "n": int(space.n)}
    else:
        action = {"kind": "box", "shape": [int(v) for v in space.shape]}
    return {"name": name, "obs_shape": [int(v) for v in env.observation_space.shape],
            "frame_stack": int(env.get_wrapper_attr("frame_stack")),
            "action_repeat": int(env.get_wrapper_attr("action_repeat")), "action_space": action}


@dataclass
class Run:
    """A run's directory read back (``load_run``)."""

    run_dir: Path
    checkpoint: Path
    """The state file the agent comes from (inside ``ckpt/latest``, or an old run's top-level one)."""
    train: TrainConfig
    agent_config: AgentConfig
    env: EnvSpec
    state: dict[str, Any] = field(repr=False)
    """The checkpoint's state dict (agent, counters, RNGs, evaluation history)."""

    @property
    def env_steps(self) -> int:
        return int(self.state["counters"]["env_steps"])

    @property
    def eval_history(self) -> list[dict[str, Any]]:
        return json.loads(self.state.get("eval_history", "[]"))

    @property
    def score(self) -> float:
        """Mean return of the latest evaluation (NaN before the first)."""
        history = self.eval_history
        return float(history[-1]["mean_return"]) if history else math.nan

    def make_agent(self, device: Any = "cpu", seed: int = 0, observation_space: gym.Space | None = None,
                   action_space: gym.Space | None = None, frame_stack: int | None = None) -> Agent:
        """The run's agent with the checkpoint's weights. Spaces and frame stack default to the recorded env
        spec; pass them (from the env being used, or a dataset) for runs that predate it."""
        import torch

        from sslrl_core.agents import build_agent

        observation_space = observation_space or self.env.observation_space()
        action_space = action_space or self.env.actions()
        frame_stack = frame_stack or self.env.frame_stack
        if observation_space is None or action_space is None or frame_stack is None:
            raise ConfigError(f"{self.run_dir}: the run predates the recorded env spec ({CONFIG} has no env "
                              "section); give the observation and action spaces and the frame stack")
        agent = build_agent(self.agent_config, observation_space, action_space, torch.device(device),
                            frame_stack=frame_stack, seed=seed)
        try:
            agent.load_state_dict(self.state["agent"])
        except (RuntimeError, KeyError) as exc:
            detail = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise ValueError(f"{self.checkpoint}: the agent does not fit observations {list(observation_space.shape)}"
                             f" and actions {action_space} ({detail})") from None
        return agent


def checkpoint_files(run_dir: str | Path) -> tuple[Path, dict[str, Any], Path | None]:
    """(state file, its state dict, replay file or None) of a run's latest checkpoint, verified against its
    manifest; an old-format run's top-level files unverified (they have no manifest)."""
    run_dir = Path(run_dir)
    ckpt = latest_checkpoint(run_dir)
    if ckpt is not None:
        files = verify_checkpoint(ckpt)["files"]
        return ckpt / STATE, read_state(ckpt / STATE), ckpt / REPLAY if REPLAY in files else None
    legacy = legacy_checkpoint(run_dir)
    if legacy is None:
        raise FileNotFoundError(f"{run_dir}: the run has no checkpoint (none was written before it stopped)")
    replay = run_dir / REPLAY
    return legacy, read_state(legacy), replay if replay.is_file() else None


def _locate(path: Path) -> tuple[Path, Path | None]:
    """(run directory, checkpoint directory or state file when ``path`` names one inside the run)."""
    if path.is_file() or path.is_symlink():
        holder = path.parent
        if (holder / MANIFEST).exists() and holder.parent.name == CKPT_DIR:
            return holder.parent.parent, path
        return holder, path
    if (path / MANIFEST).exists() and path.parent.name == CKPT_DIR:
        return path.parent.parent, path / STATE
    return path, None


def _read_config_file(path: Path) -> dict[str, Any] | None:
    if not path.is_file():
        return None
    try:
        doc = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        detail = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise ConfigError(f"{path}: not a readable run configuration ({detail})") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: not a run configuration (expected a mapping with train and agent sections)")
    return doc


def _configs(doc: dict[str, Any], where: str) -> tuple[TrainConfig, AgentConfig]:
    missing = [name for name in ("train", "agent") if name not in doc]
    if missing:
        raise ConfigError(f"{where}: not a run configuration (no {' or '.join(missing)} section)")
    train = saved_train_fields(doc["train"], drop_unknown=False) if isinstance(doc["train"], dict) else doc["train"]
    return (from_dict(TrainConfig, train, f"{where}: train"),
            from_dict(AgentConfig, doc["agent"], f"{where}: agent"))


def _env_spec(train: TrainConfig, record: Any, where: str) -> EnvSpec:
    if record is None:
        return EnvSpec(train.env, train.image_size, train.frame_stack, train.action_repeat)
    try:
        obs_shape = tuple(int(v) for v in record["obs_shape"])
        action = dict(record["action_space"])
        if action.get("kind") not in ("box", "discrete"):
            raise ValueError(f"action kind {action.get('kind')!r}")
        return EnvSpec(str(record["name"]), train.image_size or obs_shape[-1], int(record["frame_stack"]),
                       int(record["action_repeat"]), obs_shape, action)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{where}: env section is not an env spec ({exc})") from None


def load_run(path: str | Path) -> Run:
    """The run in directory ``path`` (or the one holding checkpoint file or directory ``path``): configuration,
    checkpoint state and env spec. One-line errors: FileNotFoundError for a path that is not a run or a run
    without a checkpoint, ConfigError for a corrupt configuration, CheckpointError for a corrupt checkpoint."""
    path = Path(path)
    if not path.exists() and not path.is_symlink():
        raise FileNotFoundError(f"{path}: no such run directory")
    run_dir, named = _locate(path)
    config_path = run_dir / CONFIG
    doc = _read_config_file(config_path)
    if named is None:
        if doc is None and latest_checkpoint(run_dir) is None and legacy_checkpoint(run_dir) is None:
            raise FileNotFoundError(f"{run_dir}: not a training run (no {CONFIG} and no checkpoint; "
                                    "`sslrl train --out DIR` writes one)")
        ckpt, state, _replay = checkpoint_files(run_dir)
    else:
        from sslrl_core.checkpoint import load_checkpoint

        ckpt, state = named, load_checkpoint(named)
    if doc is None:  # a checkpoint without its run directory's config.yaml: the copy inside the checkpoint
        try:
            doc = json.loads(state["config"])
        except (KeyError, TypeError, ValueError):
            raise CheckpointError(f"{ckpt}: not a training run's checkpoint (it holds no configuration)") from None
        where = f"{ckpt} (configuration)"
    else:
        where = str(config_path)
    if not isinstance(doc, dict):
        raise ConfigError(f"{where}: not a run configuration")
    train, agent_cfg = _configs(doc, where)
    if "counters" not in state or "agent" not in state:
        raise CheckpointError(f"{ckpt}: not a training run's checkpoint (no agent state or counters)")
    return Run(run_dir, ckpt, train, agent_cfg, _env_spec(train, doc.get("env"), where), state)
