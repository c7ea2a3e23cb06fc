"""Pixel SAC with augmentation and weighted SSL losses: Algorithm 1 of the paper.

``update`` runs, in this order: augment; critic update (DrQ's K/M averaging when set); actor and alpha
(every ``actor_update_freq``, conv trunk detached); EMA of the target critic (Q heads with ``critic_tau``,
encoder with ``encoder_tau``) and of the SSL momentum heads; one SSL optimiser step on the online encoder
and the SSL heads.

On an accelerator the update makes no host round trip: metrics are returned as 0-dim tensors by
``train_step`` (read them with ``sslrl_core.metrics``; ``update`` converts them, one transfer), the replay
keeps its frames on the device or gathers them into pinned memory (``sslrl_core.device_replay``), and the
next batch is sampled while the update runs where the gathers are on the host (``sslrl_core.prefetch``).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from sslrl_core.accelerator import compile_modules, configure_device
from sslrl_core.agent_state import CheckpointedAgent
from sslrl_core.augment import build_augmentation, elo_buffer_size
from sslrl_core.config import AgentConfig
from sslrl_core.device_replay import PinnedFrameReplay, make_frame_replay, to_device_replay
from sslrl_core.encoder import PixelEncoder
from sslrl_core.losses import LOSSES
from sslrl_core.losses.base import LossSpec, SSLContext, soft_update
from sslrl_core.losses.combination import SSLCombination
from sslrl_core.metrics import Metric, to_floats
from sslrl_core.networks import Actor, Critic
from sslrl_core.prefetch import PrefetchSampler
from sslrl_core.replay import Batch, FrameReplayBuffer


class SACAgent(CheckpointedAgent):
    def __init__(self, cfg: AgentConfig, obs_shape: tuple[int, int, int], action_dim: int,
                 device: str | torch.device = "cpu", num_frames: int = 3, seed: int = 0,
                 channels_last: bool = True, prefetch: bool | None = None, compile_mode: str | None = None,
                 tf32: bool = True) -> None:
        """``prefetch``: sample the next batch during the update (None: only on CUDA with a host-side replay,
        see sslrl_core.prefetch); ``compile_mode``: torch.compile mode of the conv trunks (None: eager);
        ``tf32``: allow TF32 on CUDA (sslrl_core.accelerator)."""
        self.cfg = cfg
        self.device = torch.device(device)
        configure_device(self.device, tf32)
        self.prefetch = prefetch
        self._sampler: PrefetchSampler | None = None
        self.obs_shape = tuple(obs_shape)
        self.action_dim = action_dim
        self.channels_last = channels_last
        self.num_frames = num_frames
        self.aug_generator = torch.Generator().manual_seed(seed)
        buffer_size = elo_buffer_size(cfg.rl_aug, cfg.ssl_aug)  # the authors' ELo buffer crop (centre: elo-buffer)
        self.rl_aug = build_augmentation(cfg.rl_aug, self.aug_generator, buffer_size)
        self.ssl_aug = build_augmentation(cfg.ssl_aug, self.aug_generator, buffer_size)
        size = self.rl_aug.output_size(obs_shape[-1])
        input_shape = (obs_shape[0], size, size)

        encoder = PixelEncoder(input_shape, cfg.encoder)
        self.critic = Critic(encoder, action_dim, cfg.hidden_dim).to(self.device)
        self.critic_target = copy.deepcopy(self.critic)
        for p in self.critic_target.parameters():
            p.requires_grad_(False)
        actor_encoder = PixelEncoder(input_shape, cfg.encoder, trunk=self.critic.encoder.trunk)
        self.actor = Actor(actor_encoder, action_dim, cfg.hidden_dim,
                           cfg.actor_log_std_min, cfg.actor_log_std_max).to(self.device)
        self.log_alpha = torch.tensor(np.log(cfg.init_temperature), device=self.device, requires_grad=True)
        self.target_entropy = -float(action_dim)

        self.actor_opt = torch.optim.Adam(self.actor.own_parameters(), lr=cfg.actor_lr, betas=(cfg.actor_beta, 0.999))
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=cfg.critic_lr,
                                           betas=(cfg.critic_beta, 0.999))
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr, betas=(cfg.alpha_beta, 0.999))

        # SSL modules are built last, so SAC's initialisation is identical with or without them.
        self.ssl_encoder, self.ssl_momentum_encoder = self._build_ssl_encoders(input_shape)
        spec = LossSpec(repr_dim=self.ssl_encoder.repr_dim, action_dim=action_dim, obs_shape=input_shape,
                        num_frames=num_frames, encoder_tau=cfg.encoder_tau, critic_tau=cfg.critic_tau)
        self.ssl = SSLCombination(cfg.ssl, cfg.ssl_weight_scale, spec, LOSSES).to(self.device)
        self.ssl_opt = None
        if len(self.ssl):
            params = _unique(list(self.ssl_encoder.parameters()) + self.ssl.trainable_parameters())
            self.ssl_opt = torch.optim.Adam(params, lr=cfg.ssl_lr, betas=(cfg.ssl_beta, 0.999))
        # The original CURL code: the encoder also sits in a second Adam, stepped on the same SSL gradient.
        self.ssl_encoder_opt = None
        if self.ssl_opt is not None and cfg.ssl_encoder_steps == 2:
            self.ssl_encoder_opt = torch.optim.Adam(_unique(list(self.ssl_encoder.parameters())), lr=cfg.ssl_lr,
                                                    betas=(cfg.ssl_beta, 0.999))
        if channels_last:
            for module in (self.critic, self.critic_target, self.actor, self.ssl_encoder, self.ssl_momentum_encoder):
                module.to(memory_format=torch.channels_last)
        compile_modules([self.critic.encoder.trunk, self.critic_target.encoder.trunk], compile_mode)
        self.num_updates = 0

    def _build_ssl_encoders(self, input_shape: tuple[int, int, int]) -> tuple[PixelEncoder, PixelEncoder]:
        """Separation A: SSL reads the critic's encoder. B: the SSL branch splits after the conv trunk."""
        if self.cfg.separation == "A":
            return self.critic.encoder, self.critic_target.encoder
        online = PixelEncoder(input_shape, self.cfg.encoder, trunk=self.critic.encoder.trunk).to(self.device)
        target = PixelEncoder(input_shape, self.cfg.encoder, trunk=self.critic_target.encoder.trunk).to(self.device)
        target.head.load_state_dict(online.head.state_dict())
        for p in target.head.parameters():
            p.requires_grad_(False)
        return online, target

    @property
    def alpha(self) -> torch.Tensor:
        return self.log_alpha.exp()

    # --- acting --------------------------------------------------------------------------------------
    def _to_device(self, array: np.ndarray) -> torch.Tensor:
        tensor = torch.as_tensor(array)
        return tensor.to(self.device, non_blocking=True) if self.device.type != "cpu" else tensor

    def _prep(self, images: torch.Tensor) -> torch.Tensor:
        x = images.to(self.device).float().div_(255.0)
        return x.contiguous(memory_format=torch.channels_last) if self.channels_last else x

    @torch.no_grad()
    def act(self, obs: np.ndarray, step: int = 0, eval_mode: bool = False) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.shape != self.obs_shape or obs.dtype != np.uint8:
            raise ValueError(f"agent expects uint8 observations of shape {self.obs_shape}, got {obs.dtype} {obs.shape}")
        view = self.rl_aug.eval_view(torch.from_numpy(obs)[None])
        action, _, _ = self.actor(self._prep(view), deterministic=eval_mode)
        return action[0].cpu().numpy()

    def random_action(self, rng: np.random.Generator) -> np.ndarray:
        """Uniform in [-1, 1]: the seed steps before learning starts."""
        return rng.uniform(-1.0, 1.0, self.action_dim).astype(np.float32)

    # --- learning ------------------------------------------------------------------------------------
    def make_replay(self, capacity: int) -> FrameReplayBuffer:
        """A host buffer on CPU; on an accelerator, the frames on the device where they fit."""
        return make_frame_replay(capacity, self.obs_shape, self.num_frames, (self.action_dim,), self.device)

    uniform_seed_actions = True
    """The seed steps take uniform random actions (the authors' init_steps)."""

    def load_replay(self, path) -> FrameReplayBuffer:
        return to_device_replay(FrameReplayBuffer.load(path), self.device)

    def train_step(self, replay: FrameReplayBuffer, rng: np.random.Generator, step: int = 0) -> dict[str, Metric]:
        """Sample one batch and run one update (one update per agent step, as the paper).

        The metrics are 0-dim tensors, so that nothing waits for the device here; ``sslrl_core.metrics``
        reads them when they are logged.
        """
        if self._use_prefetch(replay):
            if self._sampler is None or self._sampler.replay is not replay or self._sampler.rng is not rng:
                self.close()
                self._sampler = PrefetchSampler(replay, self.cfg.batch_size, rng, self.device)
            batch = self._sampler.next()
        else:
            batch = replay.sample(self.cfg.batch_size, rng)
        return self._update(batch, step)

    def _use_prefetch(self, replay: FrameReplayBuffer) -> bool:
        if self.prefetch is None:
            return self.device.type == "cuda" and isinstance(replay, PinnedFrameReplay)
        return self.prefetch

    def close(self) -> None:
        """Stop the prefetcher (its prepared batch is dropped and the sampling rng rewound)."""
        if self._sampler is not None:
            self._sampler.close()
            self._sampler = None

    def update(self, batch: Batch, step: int = 0) -> dict[str, float]:
        return to_floats(self._update(batch, step))

    def _update(self, batch: Batch, step: int = 0) -> dict[str, Metric]:
        cfg = self.cfg
        obs = self._to_device(batch.obs)
        next_obs = self._to_device(batch.next_obs)
        action = self._to_device(batch.action).float()
        reward = self._to_device(batch.reward).float()
        not_done = self._to_device(batch.not_done).float()
        obs_views = [self.rl_aug(obs) for _ in range(cfg.drq_m)]
        next_views = [self.rl_aug(next_obs) for _ in range(cfg.drq_k)]

        metrics = self._update_critic(obs_views, next_views, action, reward, not_done)
        if self.num_updates % cfg.actor_update_freq == 0:
            metrics.update(self._update_actor_and_alpha(obs_views[0]))
        if self.num_updates % cfg.critic_target_update_freq == 0:
            soft_update(self.critic.q1, self.critic_target.q1, cfg.critic_tau)
            soft_update(self.critic.q2, self.critic_target.q2, cfg.critic_tau)
            soft_update(self.critic.encoder, self.critic_target.encoder, cfg.encoder_tau)
            if cfg.separation == "B":
                soft_update(self.ssl_encoder.head, self.ssl_momentum_encoder.head, cfg.encoder_tau)
            self.ssl.update_momentum()
        if self.ssl_opt is not None:
            metrics.update(self._update_ssl(obs, next_obs, obs_views[0], next_views[0], action, reward, not_done))
        self.num_updates += 1
        return metrics

    def _update_critic(self, obs_views, next_views, action, reward, not_done) -> dict[str, Metric]:
        cfg = self.cfg
        batch = action.shape[0]
        with torch.no_grad():
            next_x = self._prep(torch.cat(next_views))
            next_action, next_logp, _ = self.actor(next_x)
            tq1, tq2 = self.critic_target(next_x, next_action)
            target_v = torch.min(tq1, tq2) - self.alpha.detach() * next_logp
            target_v = target_v.view(cfg.drq_k, batch, 1).mean(0)
            target_q = reward + not_done * cfg.discount * target_v
        x = self._prep(torch.cat(obs_views))
        q1, q2 = self.critic(x, action.repeat(cfg.drq_m, 1))
        target_rep = target_q.repeat(cfg.drq_m, 1)
        # Mean over the M views of each head's MSE (DrQ's Q averaging); "sum" adds one MSE per view, as the
        # official DrQ code writes its loss.
        loss = F.mse_loss(q1, target_rep) + F.mse_loss(q2, target_rep)
        if cfg.drq_q_loss == "sum":
            loss = loss * cfg.drq_m
        self.critic_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.critic_opt.step()
        return {"train/critic_loss": loss.detach(), "train/q_mean": q1.detach().mean(),
                "train/batch_reward": reward.mean()}

    def _update_actor_and_alpha(self, obs_view: torch.Tensor) -> dict[str, Metric]:
        # Actor and critic share the conv trunk: one detached trunk pass serves both heads.
        h = self.critic.encoder.trunk(self._prep(obs_view)).detach()
        action, log_prob, log_std = self.actor.from_trunk(h)
        q1, q2 = self.critic.from_trunk(h, action)
        actor_loss = (self.alpha.detach() * log_prob - torch.min(q1, q2)).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        # The critic heads received gradients from the actor loss: drop them, the critic optimiser must not see them.
        self.critic_opt.zero_grad(set_to_none=True)

        alpha_loss = (self.alpha * (-log_prob - self.target_entropy).detach()).mean()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()
        entropy = 0.5 * log_std.shape[1] * (1.0 + np.log(2 * np.pi)) + log_std.sum(-1)
        return {"train/actor_loss": actor_loss.detach(), "train/alpha_loss": alpha_loss.detach(),
                "train/alpha": self.alpha.detach(), "train/entropy": entropy.mean().detach()}

    def _update_ssl(self, obs, next_obs, obs_rl, next_obs_rl, action, reward, not_done) -> dict[str, Metric]:
        views = {
            "obs_rl": lambda: self._prep(obs_rl),
            "next_obs_rl": lambda: self._prep(next_obs_rl),
            "obs_ssl": lambda: self._prep(self.ssl_aug(obs)),
            "next_obs_ssl": lambda: self._prep(self.ssl_aug(next_obs)),
        }
        ctx = SSLContext(views=views, encoder=self.ssl_encoder, momentum_encoder=self.ssl_momentum_encoder,
                         action=action, reward=reward, not_done=not_done, actor=self.actor, critic=self.critic,
                         critic_target=self.critic_target)
        loss, metrics = self.ssl(ctx)
        self.ssl_opt.zero_grad(set_to_none=True)
        loss.backward()
        self.ssl_opt.step()
        if self.ssl_encoder_opt is not None:
            self.ssl_encoder_opt.step()
        # Heads outside the SSL optimiser (actor, critic Q) may have received gradients: clear them.
        self.actor_opt.zero_grad(set_to_none=True)
        self.critic_opt.zero_grad(set_to_none=True)
        return {f"train/{k}": v for k, v in metrics.items()}

    # --- checkpoints ---------------------------------------------------------------------------------
    STATE_PARTS = ("critic", "critic_target", "actor", "actor_opt", "critic_opt", "alpha_opt", "ssl",
                   "ssl_encoder", "ssl_momentum_encoder", "ssl_opt", "ssl_encoder_opt")
    STATE_GENERATORS = ("aug_generator",)

    def state_dict(self) -> dict[str, Any]:
        if self._sampler is not None:  # a checkpoint holds no half-drawn batch (see sslrl_core.prefetch)
            self._sampler.cancel()
        return super().state_dict()

    def _extra_state(self) -> dict[str, Any]:
        return {"log_alpha": self.log_alpha.detach().cpu()}

    def _load_extra_state(self, state: dict[str, Any]) -> None:
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"].to(self.device))


def _unique(params: list[nn.Parameter]) -> list[nn.Parameter]:
    seen: set[int] = set()
    out = []
    for p in params:
        if id(p) not in seen and p.requires_grad:
            seen.add(id(p))
            out.append(p)
    return out
