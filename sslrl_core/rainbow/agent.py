"""Data-efficient Rainbow with weighted SSL losses: Algorithm 2 of the paper.

``update`` runs, in this order: augment (two views of s and of s_{t+n}, only when a loss reads them); the SSL
losses on the augmented views; the Rainbow loss (C51 cross-entropy with double-Q targets from the noisy
target network) on the original frames (Rainbow-Aug and DrQ*: on augmented views); one weighted sum, one Adam
step over the online network and the SSL heads, gradient-norm clip; hard copy into the target network every
``target_update`` updates; EMA of the momentum encoder and the momentum SSL heads. Priorities are the
per-sample Rainbow loss only.
"""

from __future__ import annotations

import copy

import numpy as np
import torch
from torch import nn

from sslrl_core.agent_state import CheckpointedAgent
from sslrl_core.config import AgentConfig
from sslrl_core.losses import LOSSES
from sslrl_core.losses.base import LossSpec, SSLContext, momentum_copy, soft_update
from sslrl_core.losses.combination import SSLCombination
from sslrl_core.metrics import to_floats
from sslrl_core.rainbow.augment import CropPadCrop
from sslrl_core.rainbow.distributional import make_support, project_distribution
from sslrl_core.rainbow.networks import RainbowNetwork
from sslrl_core.rainbow.nstep import bootstrap_discount, discounted_return
from sslrl_core.rainbow.replay import PrioritizedFrameReplay, RainbowBatch

SSL_PROVIDES = frozenset({"action", "reward", "next_obs"})
"""What Rainbow gives an SSL loss: no actor and no critic Q(s, a) head, so curl-w-action/-critic are refused."""


class RainbowAgent(CheckpointedAgent):
    def __init__(self, cfg: AgentConfig, obs_shape: tuple[int, int, int], num_actions: int,
                 device: str | torch.device = "cpu", num_frames: int = 4, seed: int = 0) -> None:
        self.cfg = cfg
        rb = cfg.rainbow
        self.device = torch.device(device)
        self.obs_shape = tuple(obs_shape)
        self.num_actions = num_actions
        self.num_frames = num_frames
        self.aug_generator = torch.Generator().manual_seed(seed)
        self.noise_generator = torch.Generator().manual_seed(seed + 1)
        self.eval_generator = torch.Generator().manual_seed(seed + 2)
        self.aug = CropPadCrop(rb.aug_crop, rb.aug_pad, rb.aug_per_sample, self.aug_generator)
        self.aug.check_size(obs_shape[-1])

        self.online = RainbowNetwork(obs_shape, num_actions, rb.atoms, rb.hidden_dim, rb.noisy_std).to(self.device)
        self.online.reset_noise(self.noise_generator)
        self.target = copy.deepcopy(self.online)
        for p in self.target.parameters():
            p.requires_grad_(False)
        self.support = make_support(rb.v_min, rb.v_max, rb.atoms, self.device)

        # Algorithm 2's f_k: an EMA of the online encoder, read by the SSL losses only.
        self.momentum_encoder = momentum_copy(self.online.encoder).to(self.device)
        spec = LossSpec(repr_dim=self.online.encoder.repr_dim, action_dim=num_actions, discrete_actions=True,
                        obs_shape=tuple(obs_shape), num_frames=num_frames, provides=SSL_PROVIDES,
                        encoder_tau=rb.momentum_tau, critic_tau=rb.momentum_tau)
        self.ssl = SSLCombination(cfg.ssl, cfg.ssl_weight_scale, spec, LOSSES).to(self.device)
        self.params = _unique(list(self.online.parameters()) + self.ssl.trainable_parameters())
        self.optimizer = torch.optim.Adam(self.params, lr=rb.lr, eps=rb.adam_eps)
        self.num_updates = 0

    # --- acting --------------------------------------------------------------------------------------
    def _prep(self, images: torch.Tensor) -> torch.Tensor:
        return images.to(self.device).float().div_(255.0)

    @torch.no_grad()
    def q_values(self, obs: torch.Tensor) -> torch.Tensor:
        return (self.online(self._prep(obs)) * self.support).sum(-1)

    @torch.no_grad()
    def act(self, obs: np.ndarray, step: int = 0, eval_mode: bool = False) -> int:
        """Greedy in the noisy network (training) or in its mean weights with epsilon-greedy (evaluation)."""
        obs = np.asarray(obs)
        if obs.shape != self.obs_shape or obs.dtype != np.uint8:
            raise ValueError(f"agent expects uint8 observations of shape {self.obs_shape}, got {obs.dtype} {obs.shape}")
        x = torch.from_numpy(obs)[None]
        if not eval_mode:
            # Kaixhin's loop: new online noise every replay_frequency steps, before acting and learning.
            if step % self.cfg.rainbow.replay_frequency == 0:
                self.online.reset_noise(self.noise_generator)
            return int(self.q_values(x).argmax(1).item())
        if float(torch.rand(1, generator=self.eval_generator)) < self.cfg.rainbow.eval_epsilon:
            return int(torch.randint(self.num_actions, (1,), generator=self.eval_generator).item())
        self.online.eval()
        try:
            return int(self.q_values(x).argmax(1).item())
        finally:
            self.online.train()

    @property
    def uniform_seed_actions(self) -> bool:
        """False: the workspace lets the noisy network act during the seed steps (data-efficient Rainbow)."""
        return self.cfg.rainbow.uniform_seed_actions

    def random_action(self, rng: np.random.Generator) -> int:
        return int(rng.integers(self.num_actions))

    # --- learning ------------------------------------------------------------------------------------
    def make_replay(self, capacity: int) -> PrioritizedFrameReplay:
        rb = self.cfg.rainbow
        return PrioritizedFrameReplay(capacity, self.obs_shape, self.num_frames, rb.n_step, rb.priority_exponent)

    def load_replay(self, path) -> PrioritizedFrameReplay:
        return PrioritizedFrameReplay.load(path)

    def close(self) -> None:
        """Nothing runs beside a Rainbow update."""

    def priority_weight(self) -> float:
        """beta, annealed linearly from ``priority_weight`` to 1 over ``priority_weight_steps`` updates."""
        rb = self.cfg.rainbow
        return min(1.0, rb.priority_weight + (1.0 - rb.priority_weight) * self.num_updates / rb.priority_weight_steps)

    def train_step(self, replay: PrioritizedFrameReplay, rng: np.random.Generator, step: int = 0) -> dict[str, float]:
        """One update every ``replay_frequency`` agent steps, once complete n-step transitions exist."""
        if step % self.cfg.rainbow.replay_frequency or len(replay) == 0:
            return {}
        beta = self.priority_weight()
        batch = replay.sample(self.cfg.batch_size, rng, beta)
        metrics, priorities = self.update(batch)
        replay.update_priorities(batch.indices, priorities)
        metrics["train/priority_weight"] = beta
        return metrics

    def update(self, batch: RainbowBatch) -> tuple[dict[str, float], np.ndarray]:
        """Algorithm 2 on one batch; returns the metrics and the new priorities (per-sample Rainbow loss)."""
        cfg, rb = self.cfg, self.cfg.rainbow
        obs = torch.as_tensor(batch.obs).to(self.device)
        next_obs = torch.as_tensor(batch.next_obs).to(self.device)
        action = torch.as_tensor(batch.action).to(self.device).long()
        rewards = torch.as_tensor(batch.rewards).to(self.device)
        if rb.reward_clip > 0:
            rewards = rewards.clamp(-rb.reward_clip, rb.reward_clip)
        returns = discounted_return(rewards, cfg.discount)
        terminal = torch.as_tensor(batch.terminal).to(self.device)
        bootstrap = bootstrap_discount(torch.as_tensor(batch.steps).to(self.device), terminal, cfg.discount)
        weights = torch.as_tensor(batch.weights).to(self.device)

        # s_a, s_a' and s_p, s_p': drawn lazily, so a preset pays only for the views it reads.
        views: dict[str, torch.Tensor] = {}

        def view(name: str) -> torch.Tensor:
            if name not in views:
                views[name] = self._prep(self.aug(next_obs if name.startswith("next") else obs))
            return views[name]

        metrics: dict[str, float] = {}
        total = 0.0
        if len(self.ssl):
            ctx = SSLContext(views={name: (lambda n=name: view(n)) for name in
                                    ("obs_rl", "next_obs_rl", "obs_ssl", "next_obs_ssl")},
                             encoder=self.online.encoder, momentum_encoder=self.momentum_encoder,
                             action=action, reward=returns[:, None], not_done=(1.0 - terminal)[:, None])
            ssl_loss, ssl_metrics = self.ssl(ctx)
            total = (1.0 if rb.ssl_coeff is None else rb.ssl_coeff) * ssl_loss  # None: unresolved, 1
            metrics.update({f"train/{k}": v for k, v in to_floats(ssl_metrics).items()})

        if rb.rl_augment:
            obs_views = [view("obs_rl")] + [self._prep(self.aug(obs)) for _ in range(cfg.drq_m - 1)]
            next_views = [view("next_obs_rl")] + [self._prep(self.aug(next_obs)) for _ in range(cfg.drq_k - 1)]
        else:
            obs_views, next_views = [self._prep(obs)], [self._prep(next_obs)]
        rl_loss, q_mean = self._rainbow_loss(obs_views, next_views, action, returns, bootstrap)
        weighted_rl = (weights * rl_loss).mean()
        total = total + weighted_rl

        self.optimizer.zero_grad(set_to_none=True)
        total.backward()
        grad_norm = nn.utils.clip_grad_norm_(self.params, rb.max_grad_norm)
        self.optimizer.step()
        self.num_updates += 1
        if self.num_updates % rb.target_update == 0:
            self.target.load_state_dict(self.online.state_dict())
        if len(self.ssl):
            soft_update(self.online.encoder, self.momentum_encoder, rb.momentum_tau)
            self.ssl.update_momentum()

        metrics.update({"train/rl_loss": float(weighted_rl.detach()), "train/total_loss": float(total.detach()),
                        "train/grad_norm": float(grad_norm), "train/batch_return": float(returns.mean()),
                        "train/q_mean": q_mean})
        return metrics, rl_loss.detach().cpu().numpy()

    def _rainbow_loss(self, obs_views: list[torch.Tensor], next_views: list[torch.Tensor], action: torch.Tensor,
                      returns: torch.Tensor, bootstrap: torch.Tensor) -> tuple[torch.Tensor, float]:
        """Per-sample C51 cross-entropy, averaged over the M views of s; targets averaged over the K views of s'.

        Also returns the mean Q(s, a) of the batch, for logging.
        """
        batch = action.shape[0]
        rows = torch.arange(batch, device=self.device)
        k, m = len(next_views), len(obs_views)
        with torch.no_grad():
            next_x = torch.cat(next_views)
            # Double Q: the online network picks a*, the target network (with fresh noise) scores it.
            next_q = (self.online(next_x) * self.support).sum(-1)
            best = next_q.argmax(1)
            self.target.reset_noise(self.noise_generator)
            target_probs = self.target(next_x)[torch.arange(k * batch, device=self.device), best]
            projected = project_distribution(target_probs, returns.repeat(k), bootstrap.repeat(k), self.support)
            target = projected.view(k, batch, -1).mean(0)
        log_probs = self.online(torch.cat(obs_views), log=True)
        log_p_a = log_probs.view(m, batch, self.num_actions, -1)[:, rows, action]  # (M, B, atoms)
        q_mean = float((log_p_a.detach().exp() * self.support).sum(-1).mean())
        return -(target[None] * log_p_a).sum(-1).mean(0), q_mean

    # --- checkpoints ---------------------------------------------------------------------------------
    STATE_PARTS = ("online", "target", "momentum_encoder", "ssl", "optimizer")
    STATE_GENERATORS = ("aug_generator", "noise_generator", "eval_generator")


def _unique(params: list[nn.Parameter]) -> list[nn.Parameter]:
    seen: set[int] = set()
    out = []
    for p in params:
        if id(p) not in seen and p.requires_grad:
            seen.add(id(p))
            out.append(p)
    return out
