"""State-based SAC: the agent that collects the paper's analysis dataset (cartpole swingup, five runs).

The paper picks an agent unlike every pixel method it benchmarks, so that the dataset is unbiased. It is
SAC on the proprioceptive state with the pixel agent's actor and critic heads (``sslrl_core.networks``) on
an identity "encoder", and a plain state replay ring.

It is also a workspace agent (``algo: state-sac``, preset ``state-sac``): ``sslrl train --agent state-sac --env
twin:reacher --env-arg obs_mode=state`` learns the robot task from the tip and cube positions, which is the check
that the task itself is learnable.
"""

from __future__ import annotations

import copy
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sslrl_core.agent_state import CheckpointedAgent
from sslrl_core.losses.base import soft_update
from sslrl_core.networks import Actor, Critic


@dataclass
class StateSACConfig:
    """pytorch_sac's DMControl state defaults (Yarats & Kostrikov), a common state-SAC baseline."""

    hidden_dim: int = 1024
    discount: float = 0.99
    init_temperature: float = 0.1
    lr: float = 1e-4
    """Critic learning rate, and the actor's and the temperature's unless they are given."""
    actor_lr: float | None = None
    alpha_lr: float | None = None
    batch_size: int = 1024
    critic_tau: float = 0.005
    actor_update_freq: int = 1
    critic_target_update_freq: int = 2
    log_std_min: float = -5.0
    log_std_max: float = 2.0


class IdentityEncoder(nn.Module):
    """The interface of ``PixelEncoder`` for a state vector: no parameters, ``repr_dim`` = state size."""

    def __init__(self, state_dim: int) -> None:
        super().__init__()
        self.repr_dim = state_dim
        self.trunk = nn.Identity()
        self.head = nn.Identity()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x

    def head_parameters(self) -> list[nn.Parameter]:
        return []


class BoundsScaler(IdentityEncoder):
    """The identity encoder's interface, mapping a bounded state space's box onto [-1, 1] per dimension.

    Positions in metres move a few hundredths between "near" and "far" (the reacher's 30 mm success sphere is
    0.03): unscaled, the first layer sees nearly constant inputs and state SAC needed 9k steps on the twin
    reacher; scaled, 5k (seeds 0 and 1). No parameters, and not in the checkpoint: the bounds come from the env."""

    def __init__(self, low: np.ndarray, high: np.ndarray) -> None:
        super().__init__(len(low))
        low, high = np.asarray(low, np.float32), np.asarray(high, np.float32)
        if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(high > low)):
            raise ValueError(f"BoundsScaler needs finite bounds with high > low, got {low} .. {high}")
        self.register_buffer("centre", torch.from_numpy((high + low) / 2), persistent=False)
        self.register_buffer("half_range", torch.from_numpy((high - low) / 2), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return (x - self.centre) / self.half_range


def state_encoder(state_dim: int, bounds: tuple[np.ndarray, np.ndarray] | None) -> IdentityEncoder:
    return IdentityEncoder(state_dim) if bounds is None else BoundsScaler(*bounds)


def finite_bounds(space: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """A Box space's (low, high) when every bound is finite (then the agent scales by them), else None."""
    low, high = getattr(space, "low", None), getattr(space, "high", None)
    if low is None or high is None or not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        return None
    return np.asarray(low, np.float32), np.asarray(high, np.float32)


def state_sac_config(cfg: Any) -> StateSACConfig:
    """The StateSACConfig of an AgentConfig (``algo: state-sac``): the SAC fields, no encoder, no SSL."""
    from sslrl_core.config import ConfigError

    if cfg.ssl:
        raise ConfigError(f"agent {cfg.name!r}: state SAC has no encoder for SSL losses; remove agent.ssl")
    return StateSACConfig(hidden_dim=cfg.hidden_dim, discount=cfg.discount, init_temperature=cfg.init_temperature,
                          lr=cfg.critic_lr, actor_lr=cfg.actor_lr, alpha_lr=cfg.alpha_lr, batch_size=cfg.batch_size,
                          critic_tau=cfg.critic_tau, actor_update_freq=cfg.actor_update_freq,
                          critic_target_update_freq=cfg.critic_target_update_freq,
                          log_std_min=cfg.actor_log_std_min, log_std_max=cfg.actor_log_std_max)


class StateReplay:
    """(s, a, r, s', not_done) rings; time limits bootstrap as in the pixel buffer.

    Filled either whole transitions at a time (``add_transition``) or as the workspace fills a pixel buffer:
    ``add_reset(obs)`` at an episode's start, then ``add(action, reward, next_obs, terminated, truncated)``."""

    def __init__(self, capacity: int, state_dim: int, action_dim: int) -> None:
        self.capacity = capacity
        self.state = np.zeros((capacity, state_dim), np.float32)
        self.next_state = np.zeros((capacity, state_dim), np.float32)
        self.action = np.zeros((capacity, action_dim), np.float32)
        self.reward = np.zeros((capacity, 1), np.float32)
        self.not_done = np.zeros((capacity, 1), np.float32)
        self.size = self.index = 0
        self.transitions_written = 0
        self._last: np.ndarray | None = None

    def add_transition(self, state, action, reward: float, next_state, terminated: bool) -> None:
        i = self.index
        self.state[i], self.action[i], self.reward[i] = state, action, reward
        self.next_state[i], self.not_done[i] = next_state, 0.0 if terminated else 1.0
        self.index = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.transitions_written += 1

    def add_reset(self, obs) -> None:
        self._last = np.asarray(obs, np.float32)

    def add(self, action, reward: float, next_obs, terminated: bool, truncated: bool = False) -> None:
        if self._last is None:
            raise RuntimeError("StateReplay.add before add_reset: an episode needs its first observation")
        self.add_transition(self._last, action, reward, next_obs, terminated)
        self._last = np.asarray(next_obs, np.float32)

    _ARRAYS = ("state", "next_state", "action", "reward", "not_done")

    def save(self, path: str | os.PathLike) -> None:
        """Write atomically (tmp file + rename), as the frame buffer does."""
        path = Path(path)
        tmp = path.with_name(path.name + ".tmp")
        with open(tmp, "wb") as fh:
            np.savez(fh, **{name: getattr(self, name) for name in self._ARRAYS}, size=self.size, index=self.index,
                     transitions_written=self.transitions_written,
                     last=self._last if self._last is not None else np.zeros(0, np.float32))
        os.replace(tmp, path)

    @classmethod
    def load(cls, path: str | os.PathLike) -> StateReplay:
        with np.load(path, allow_pickle=False) as data:
            buf = cls(data["state"].shape[0], data["state"].shape[1], data["action"].shape[1])
            for name in cls._ARRAYS:
                getattr(buf, name)[:] = data[name]
            buf.size, buf.index = int(data["size"]), int(data["index"])
            buf.transitions_written = int(data["transitions_written"])
            buf._last = data["last"].copy() if data["last"].size else None
        return buf

    def sample(self, batch_size: int, rng: np.random.Generator) -> tuple[torch.Tensor, ...]:
        idx = rng.integers(0, self.size, batch_size)
        return tuple(torch.from_numpy(a[idx]) for a in (self.state, self.action, self.reward, self.next_state,
                                                         self.not_done))


class StateSACAgent(CheckpointedAgent):
    """The workspace's agent verbs (``sslrl_core.protocols.Agent``) over a state vector."""

    STATE_PARTS = ("critic", "critic_target", "actor", "actor_opt", "critic_opt", "alpha_opt")
    uniform_seed_actions = True

    def __init__(self, state_dim: int, action_dim: int, cfg: StateSACConfig | None = None, seed: int = 0,
                 device: str | torch.device = "cpu",
                 state_bounds: tuple[np.ndarray, np.ndarray] | None = None) -> None:
        """state_bounds: (low, high) of a bounded state space; the inputs are then scaled onto [-1, 1]."""
        self.cfg = cfg = cfg or StateSACConfig()
        self.device = torch.device(device)
        torch.manual_seed(seed)
        self.state_dim, self.action_dim = state_dim, action_dim
        self.critic = Critic(state_encoder(state_dim, state_bounds), action_dim, cfg.hidden_dim).to(self.device)
        self.critic_target = copy.deepcopy(self.critic)
        for p in self.critic_target.parameters():
            p.requires_grad_(False)
        self.actor = Actor(state_encoder(state_dim, state_bounds), action_dim, cfg.hidden_dim, cfg.log_std_min,
                           cfg.log_std_max).to(self.device)
        self.log_alpha = torch.tensor(np.log(cfg.init_temperature), device=self.device, requires_grad=True)
        self.target_entropy = -float(action_dim)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr or cfg.lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr or cfg.lr)
        self.num_updates = 0

    @torch.no_grad()
    def act(self, obs: np.ndarray, step: int = 0, eval_mode: bool = False) -> np.ndarray:
        action, _, _ = self.actor(torch.as_tensor(obs, dtype=torch.float32, device=self.device)[None],
                                  deterministic=eval_mode)
        return action[0].cpu().numpy()

    def random_action(self, rng: np.random.Generator) -> np.ndarray:
        return rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32)

    def make_replay(self, capacity: int) -> StateReplay:
        return StateReplay(capacity, self.state_dim, self.action_dim)

    def load_replay(self, path: str | os.PathLike) -> StateReplay:
        return StateReplay.load(path)

    def train_step(self, replay: StateReplay, rng: np.random.Generator, step: int = 0) -> dict[str, float]:
        return {f"train/{k.split('/', 1)[1]}": v for k, v in self.update(replay, rng).items()}

    def close(self) -> None:
        return None

    def _extra_state(self) -> dict[str, Any]:
        return {"log_alpha": self.log_alpha.detach().cpu()}

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])

    def update(self, replay: StateReplay, rng: np.random.Generator) -> dict[str, float]:
        cfg = self.cfg
        state, action, reward, next_state, not_done = (t.to(self.device) for t in replay.sample(cfg.batch_size, rng))
        alpha = self.log_alpha.exp().detach()
        with torch.no_grad():
            next_action, next_logp, _ = self.actor(next_state)
            target_v = torch.min(*self.critic_target(next_state, next_action)) - alpha * next_logp
            target_q = reward + not_done * cfg.discount * target_v
        q1, q2 = self.critic(state, action)
        critic_loss = F.mse_loss(q1, target_q) + F.mse_loss(q2, target_q)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        metrics = {"state_sac/critic_loss": float(critic_loss.detach())}
        if self.num_updates % cfg.actor_update_freq == 0:
            pi, logp, _ = self.actor(state)
            actor_loss = (alpha * logp - torch.min(*self.critic(state, pi))).mean()
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.backward()
            self.actor_opt.step()
            self.critic_opt.zero_grad(set_to_none=True)  # the actor loss reached the Q heads: not a critic step
            alpha_loss = (self.log_alpha.exp() * (-logp - self.target_entropy).detach()).mean()
            self.alpha_opt.zero_grad(set_to_none=True)
            alpha_loss.backward()
            self.alpha_opt.step()
            metrics["state_sac/actor_loss"] = float(actor_loss.detach())
            metrics["state_sac/alpha"] = float(alpha)
            metrics["state_sac/entropy"] = float(-logp.detach().mean())
        if self.num_updates % cfg.critic_target_update_freq == 0:
            soft_update(self.critic, self.critic_target, cfg.critic_tau)
        self.num_updates += 1
        return metrics
