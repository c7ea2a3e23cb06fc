"""State-based SAC: the agent that collects the paper's analysis dataset (cartpole swingup, five runs).

The paper picks an agent unlike every pixel method it benchmarks, so that the dataset is unbiased. It is
SAC on the proprioceptive state with the pixel agent's actor and critic heads (``sslrl_core.networks``) on
an identity "encoder", and a plain state replay ring.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sslrl_core.losses.base import soft_update
from sslrl_core.networks import Actor, Critic


@dataclass
class StateSACConfig:
    """pytorch_sac's DMControl state defaults (Yarats & Kostrikov), a common state-SAC baseline."""

    hidden_dim: int = 1024
    discount: float = 0.99
    init_temperature: float = 0.1
    lr: float = 1e-4
    """Actor, critic and temperature learning rate."""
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


class StateReplay:
    """(s, a, r, s', not_done) rings; time limits bootstrap as in the pixel buffer."""

    def __init__(self, capacity: int, state_dim: int, action_dim: int) -> None:
        self.capacity = capacity
        self.state = np.zeros((capacity, state_dim), np.float32)
        self.next_state = np.zeros((capacity, state_dim), np.float32)
        self.action = np.zeros((capacity, action_dim), np.float32)
        self.reward = np.zeros((capacity, 1), np.float32)
        self.not_done = np.zeros((capacity, 1), np.float32)
        self.size = self.index = 0

    def add(self, state, action, reward: float, next_state, terminated: bool) -> None:
        i = self.index
        self.state[i], self.action[i], self.reward[i] = state, action, reward
        self.next_state[i], self.not_done[i] = next_state, 0.0 if terminated else 1.0
        self.index = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> tuple[torch.Tensor, ...]:
        idx = rng.integers(0, self.size, batch_size)
        return tuple(torch.from_numpy(a[idx]) for a in (self.state, self.action, self.reward, self.next_state,
                                                         self.not_done))


class StateSACAgent:
    def __init__(self, state_dim: int, action_dim: int, cfg: StateSACConfig | None = None, seed: int = 0) -> None:
        self.cfg = cfg = cfg or StateSACConfig()
        torch.manual_seed(seed)
        self.action_dim = action_dim
        self.critic = Critic(IdentityEncoder(state_dim), action_dim, cfg.hidden_dim)
        self.critic_target = copy.deepcopy(self.critic)
        for p in self.critic_target.parameters():
            p.requires_grad_(False)
        self.actor = Actor(IdentityEncoder(state_dim), action_dim, cfg.hidden_dim, cfg.log_std_min, cfg.log_std_max)
        self.log_alpha = torch.tensor(np.log(cfg.init_temperature), requires_grad=True)
        self.target_entropy = -float(action_dim)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.lr)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.lr)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.lr)
        self.num_updates = 0

    @torch.no_grad()
    def act(self, state: np.ndarray, eval_mode: bool = False) -> np.ndarray:
        action, _, _ = self.actor(torch.as_tensor(state, dtype=torch.float32)[None], deterministic=eval_mode)
        return action[0].numpy()

    def update(self, replay: StateReplay, rng: np.random.Generator) -> dict[str, float]:
        cfg = self.cfg
        state, action, reward, next_state, not_done = replay.sample(cfg.batch_size, rng)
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
        if self.num_updates % cfg.critic_target_update_freq == 0:
            soft_update(self.critic, self.critic_target, cfg.critic_tau)
        self.num_updates += 1
        return metrics
