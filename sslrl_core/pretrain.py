"""The paper's pre-training framework (section "Observation on Pretraining Framework").

Pretrain-X: the encoder is trained with the SSL loss(es) of preset X only, on batches of a replay buffer
collected by SAC-Aug(100) (Pretrain-X) or by a random policy (Pretrain-Random-X), for as many updates as
the online stage makes; then online SAC-Aug(100) starts from that encoder (conv trunk, fc, LayerNorm), which
RL keeps tuning. Longer-X: joint learning with X for the same total environment steps as pre-training data
plus online steps. Configurations are data: ``config/pretrain/NAME.yaml``.
"""

from __future__ import annotations

import json
import os
import pickle
import zipfile
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml
from tqdm import tqdm

from sslrl_core.config import CONFIG_ROOT, AgentConfig, ConfigError, deep_merge, from_dict
from sslrl_core.losses.base import SSLContext, soft_update
from sslrl_core.metrics import to_floats
from sslrl_core.replay import Batch, FrameReplayBuffer
from sslrl_core.sac import SACAgent

PRETRAIN_DIR = CONFIG_ROOT / "pretrain"
ENCODER_FORMAT = 1
MODES = ("pretrain", "longer")


@dataclass
class PretrainConfig:
    """One experiment of the paper's pre-training table."""

    name: str = ""
    description: str = ""
    mode: str = "pretrain"
    """pretrain: SSL-only encoder training on a bag, then online ``online_agent`` from that encoder.
    longer: joint learning with ``ssl_agent`` for ``collect_steps + online_steps`` environment steps."""
    ssl_agent: str = "curl"
    """Agent preset X: its SSL losses, weights, views and encoder train the encoder (or, for longer, the run)."""
    data: str = "sac-aug-100"
    """Who collects the pre-training bag: an agent preset trained online while recording, or ``random``."""
    collect_steps: int = 100_000
    """Environment steps of the pre-training data (the table's "Pretraining env. step")."""
    online_agent: str = "sac-aug-100"
    online_steps: int = 100_000
    pretrain_updates: int | None = None
    """SSL updates; None: as many as the online stage's agent steps (the paper's matched model updates)."""

    @property
    def total_env_steps(self) -> int:
        """Environment steps the experiment consumes: what a Longer configuration matches."""
        return self.collect_steps + self.online_steps


def available_pretrain_configs(root: Path = PRETRAIN_DIR) -> list[str]:
    return sorted(p.stem for p in root.glob("*.yaml") if not p.stem.startswith("_"))


def _load_dict(path: Path, root: Path, chain: tuple[str, ...] = ()) -> dict[str, Any]:
    if path.stem in chain:
        raise ConfigError(f"pretrain config inheritance loop: {' -> '.join(chain + (path.stem,))}")
    data = yaml.safe_load(path.read_text()) or {}
    parent = data.pop("inherit", None)
    if parent is not None:
        parent_path = root / f"{parent}.yaml"
        if not parent_path.is_file():
            raise ConfigError(f"{path}: inherits unknown pretrain config {parent!r}")
        data = deep_merge(_load_dict(parent_path, root, chain + (path.stem,)), data)
    return data


def load_pretrain_config(name_or_path: str, root: Path = PRETRAIN_DIR) -> PretrainConfig:
    """A named configuration (``config/pretrain/NAME.yaml``) or a YAML file, validated."""
    path = Path(name_or_path)
    if not (path.suffix in (".yaml", ".yml") and path.is_file()):
        path = root / f"{name_or_path}.yaml"
        if not path.is_file():
            raise ConfigError(f"unknown pretrain config {name_or_path!r}; known: "
                              f"{', '.join(available_pretrain_configs(root))} (or a path to a YAML file)")
    data = _load_dict(path, root)
    data.setdefault("name", path.stem)
    cfg = from_dict(PretrainConfig, data, "pretrain")
    if cfg.mode not in MODES:
        raise ConfigError(f"pretrain.mode must be one of {MODES}, got {cfg.mode!r}")
    if cfg.collect_steps < 0 or cfg.online_steps < 1:
        raise ConfigError("pretrain.collect_steps must be >= 0 and online_steps >= 1")
    if cfg.pretrain_updates is not None and cfg.pretrain_updates < 1:
        raise ConfigError("pretrain.pretrain_updates must be >= 1 (or null for matched updates)")
    return cfg


# --- stage 1: SSL-only encoder training ------------------------------------------------------------------
def _tensor(agent: SACAgent, array: np.ndarray) -> torch.Tensor:
    return torch.as_tensor(array).to(agent.device)


def _prep(agent: SACAgent, images: torch.Tensor) -> torch.Tensor:
    x = images.to(agent.device).float().div_(255.0)
    return x.contiguous(memory_format=torch.channels_last) if agent.channels_last else x


def ssl_update(agent: SACAgent, batch: Batch, update: int) -> dict[str, float]:
    """Algorithm 1 without its SAC step: augment; EMA of the momentum encoder and heads; SSL step."""
    cfg = agent.cfg
    obs, next_obs = _tensor(agent, batch.obs), _tensor(agent, batch.next_obs)
    obs_rl, next_obs_rl = agent.rl_aug(obs), agent.rl_aug(next_obs)
    if update % cfg.critic_target_update_freq == 0:
        # The momentum encoder follows the online one exactly as in joint learning.
        soft_update(agent.critic.encoder, agent.critic_target.encoder, cfg.encoder_tau)
        if cfg.separation == "B":
            soft_update(agent.ssl_encoder.head, agent.ssl_momentum_encoder.head, cfg.encoder_tau)
        agent.ssl.update_momentum()
    views = {
        "obs_rl": lambda: _prep(agent, obs_rl),
        "next_obs_rl": lambda: _prep(agent, next_obs_rl),
        "obs_ssl": lambda: _prep(agent, agent.ssl_aug(obs)),
        "next_obs_ssl": lambda: _prep(agent, agent.ssl_aug(next_obs)),
    }
    ctx = SSLContext(views=views, encoder=agent.ssl_encoder, momentum_encoder=agent.ssl_momentum_encoder,
                     action=_tensor(agent, batch.action).float(), reward=_tensor(agent, batch.reward).float(),
                     not_done=_tensor(agent, batch.not_done).float(), actor=agent.actor, critic=agent.critic,
                     critic_target=agent.critic_target)
    loss, metrics = agent.ssl(ctx)
    agent.ssl_opt.zero_grad(set_to_none=True)
    loss.backward()
    agent.ssl_opt.step()
    # Losses that read the (untrained) actor or Q heads left gradients there; nothing else steps on them.
    agent.actor.zero_grad(set_to_none=True)
    agent.critic.zero_grad(set_to_none=True)
    return {f"pretrain/{k}": v for k, v in to_floats(metrics).items()}


def pretrain_encoder(agent_cfg: AgentConfig, replay: FrameReplayBuffer, updates: int, *, seed: int = 0,
                     device: str | torch.device = "cpu", progress: bool = True, log_every: int = 100,
                     log: Callable[[int, dict[str, float]], None] | None = None) -> SACAgent:
    """Train the encoder of a fresh ``agent_cfg`` agent with its SSL losses only, on batches of ``replay``."""
    if not agent_cfg.ssl:
        raise ConfigError(f"agent {agent_cfg.name!r} has no SSL loss: nothing to pre-train the encoder with")
    if len(replay) == 0:
        raise ValueError("cannot pre-train on an empty replay buffer")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    agent = SACAgent(agent_cfg, replay.obs_shape, int(np.prod(replay.action_shape)), device,
                     num_frames=replay.frame_stack, seed=seed)
    if agent.ssl_opt is None:
        raise ConfigError(f"agent {agent_cfg.name!r}: every SSL weight is zero; nothing to pre-train with")
    window: dict[str, list[float]] = {}
    for update in tqdm(range(updates), desc=f"pretrain {agent_cfg.name}", unit="upd", disable=not progress,
                       dynamic_ncols=True):
        for key, value in ssl_update(agent, replay.sample(agent_cfg.batch_size, rng), update).items():
            window.setdefault(key, []).append(value)
        if log is not None and ((update + 1) % log_every == 0 or update + 1 == updates):
            log(update + 1, {k: float(np.mean(v)) for k, v in window.items()})
            window.clear()
    return agent


# --- the encoder file and stage 2's initialisation -------------------------------------------------------
def save_encoder(agent: SACAgent, path: str | Path, info: dict[str, Any] | None = None) -> None:
    """State only (weights-only loadable): the encoder, its configuration and input shape, provenance."""
    path = Path(path)
    state = {"format": ENCODER_FORMAT, "encoder": agent.critic.encoder.state_dict(),
             "encoder_cfg": json.dumps(asdict(agent.cfg.encoder), sort_keys=True),
             "input_shape": list(agent.critic.encoder.trunk.obs_shape), "info": json.dumps(info or {})}
    tmp = path.with_name(path.name + ".tmp")
    torch.save(state, tmp)
    os.replace(tmp, path)


def load_encoder(path: str | Path) -> dict[str, Any]:
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise ValueError(f"pre-trained encoder {path}: no such file") from None
    except (OSError, RuntimeError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile, KeyError, IndexError) as exc:
        detail = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        if "weights only" in detail.lower() or "weights_only" in detail:  # torch's advice to unpickle it anyway
            detail = "it holds Python objects, not only tensors (not a file of `sslrl pretrain encoder`)"
        raise ValueError(f"cannot read pre-trained encoder {path}: {detail}") from None
    if not isinstance(state, dict) or state.get("format") != ENCODER_FORMAT or "encoder_cfg" not in state:
        raise ValueError(f"{path} is not a pre-trained encoder file (format {ENCODER_FORMAT})")
    return state


def init_agent_encoder(agent: SACAgent, path: str | Path) -> None:
    """Start ``agent`` from a pre-trained encoder: critic, target and SSL encoders, and the actor's head
    (the actor shares the critic's conv trunk). Architectures must match exactly."""
    state = load_encoder(path)
    mine = json.dumps(asdict(agent.cfg.encoder), sort_keys=True)
    if state["encoder_cfg"] != mine:
        raise ConfigError(f"pre-trained encoder {path} has encoder config {state['encoder_cfg']}, the agent has "
                          f"{mine}; set the same encoder fields (e.g. --set encoder.tanh=true)")
    shape = list(agent.critic.encoder.trunk.obs_shape)
    if state["input_shape"] != shape:
        raise ConfigError(f"pre-trained encoder {path} takes inputs {state['input_shape']}, the agent feeds {shape} "
                          "(frame stack, cameras and the augmentation's out_size must match)")
    weights = state["encoder"]
    head = {k.removeprefix("head."): v for k, v in weights.items() if k.startswith("head.")}
    with torch.no_grad():
        agent.critic.encoder.load_state_dict(weights)
        agent.critic_target.encoder.load_state_dict(weights)
        agent.actor.encoder.head.load_state_dict(head)
        if agent.cfg.separation == "B":
            agent.ssl_encoder.head.load_state_dict(head)
            agent.ssl_momentum_encoder.head.load_state_dict(head)
