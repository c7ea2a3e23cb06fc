"""Benchmark of the learning core; prints one JSON object. Every figure is a ratio measured in this run.

- replay memory per transition (100x100, 3 stacked RGB frames) vs separate obs/next_obs storage;
- full SAC-Aug(100) update (sample + augment + update) at batch 32/128/512, median of several, vs a
  straightforward reference: obs and next_obs stored separately, float conversion before a per-sample crop
  loop, NCHW tensors, and separate conv passes for the actor and the critic in the actor update;
- the full update of CURL and ELo-SACv3 next to SAC-Aug(100) (batch --ssl-batch);
- DMControl cheetah-run env steps per second with stock and fast render settings, and their pixel difference.

Usage: python benchmarks/bench_core.py [--batches 32 128 512] [--reps 5] [--threads 2] [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

import numpy as np
import torch

os.environ.setdefault("MUJOCO_GL", "egl")

from sim_twin.dmc import make_env  # noqa: E402
from sslrl_core.config import load_agent_config  # noqa: E402
from sslrl_core.replay import Batch, FrameReplayBuffer  # noqa: E402
from sslrl_core.sac import SACAgent  # noqa: E402

OBS = (9, 100, 100)
ACTION_DIM = 6


class SeparateObsReplay:
    """The reference layout of CURL/RAD/ELo: every transition stores both full frame stacks."""

    def __init__(self, capacity: int) -> None:
        self.obs = np.zeros((capacity, *OBS), np.uint8)
        self.next_obs = np.zeros((capacity, *OBS), np.uint8)
        self.action = np.zeros((capacity, ACTION_DIM), np.float32)
        self.reward = np.zeros((capacity, 1), np.float32)
        self.not_done = np.zeros((capacity, 1), np.float32)
        self.size = 0

    def add(self, obs, action, reward, next_obs) -> None:
        i = self.size
        self.obs[i], self.next_obs[i], self.action[i] = obs, next_obs, action
        self.reward[i], self.not_done[i] = reward, 1
        self.size += 1

    def nbytes(self) -> int:
        return sum(a.nbytes for a in (self.obs, self.next_obs, self.action, self.reward, self.not_done))

    def sample(self, batch: int, rng: np.random.Generator):
        idx = rng.integers(0, self.size, batch)
        return self.obs[idx], self.action[idx], self.reward[idx], self.next_obs[idx], self.not_done[idx]


def per_sample_crop(x: torch.Tensor, size: int, rng: np.random.Generator) -> torch.Tensor:
    """Reference crop: float conversion first, then a Python loop of slices."""
    x = x.float()
    out = torch.empty((x.shape[0], x.shape[1], size, size))
    span = x.shape[-1] - size
    for i in range(x.shape[0]):
        t, l = rng.integers(0, span + 1, 2)
        out[i] = x[i, :, t:t + size, l:l + size]
    return out


class ReferenceAgent(SACAgent):
    """Same math as SACAgent; the actor update runs the shared conv trunk twice, as CURL's code does."""

    def _update_actor_and_alpha(self, obs_view):
        x = self._prep(obs_view)
        action, log_prob, log_std = self.actor(x, detach_trunk=True)
        q1, q2 = self.critic.from_trunk(self.critic.encoder.trunk(x).detach(), action)
        actor_loss = (self.alpha.detach() * log_prob - torch.min(q1, q2)).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        self.critic_opt.zero_grad(set_to_none=True)
        alpha_loss = (self.alpha * (-log_prob - self.target_entropy).detach()).mean()
        self.alpha_opt.zero_grad(set_to_none=True)
        alpha_loss.backward()
        self.alpha_opt.step()
        return {}

    def _prep(self, images):
        return images.float().div(255.0) if images.dtype == torch.uint8 else images / 255.0


def reference_update(agent: ReferenceAgent, replay: SeparateObsReplay, batch: int, rng) -> None:
    obs, action, reward, next_obs, not_done = replay.sample(batch, rng)
    obs_v = per_sample_crop(torch.from_numpy(obs), 84, rng)
    next_v = per_sample_crop(torch.from_numpy(next_obs), 84, rng)
    a, r, nd = (torch.from_numpy(v) for v in (action, reward, not_done))
    agent._update_critic([obs_v], [next_v], a, r, nd)
    if agent.num_updates % 2 == 0:
        agent._update_actor_and_alpha(obs_v)
    agent.num_updates += 1


def fill(capacity: int, rng: np.random.Generator):
    ours = FrameReplayBuffer(capacity, OBS, 3, (ACTION_DIM,))
    ref = SeparateObsReplay(capacity)
    def first_obs():  # a fresh episode repeats its first frame, as the env's frame stack does
        return np.tile(rng.integers(0, 256, (3, 100, 100), dtype=np.uint8), (3, 1, 1))

    obs = first_obs()
    ours.add_reset(obs)
    for t in range(capacity):
        next_obs = np.concatenate([obs[3:], rng.integers(0, 256, (3, 100, 100), dtype=np.uint8)])
        action = rng.uniform(-1, 1, ACTION_DIM).astype(np.float32)
        last = (t + 1) % 250 == 0
        ours.add(action, 0.0, next_obs, False, last)
        ref.add(obs, action, 0.0, next_obs)
        obs = next_obs
        if last and t + 1 < capacity:
            obs = first_obs()
            ours.add_reset(obs)
    return ours, ref


def bench_updates(batches: list[int], reps: int, rng) -> dict:
    ours_buf, ref_buf = fill(4000, rng)
    cfg = load_agent_config("sac-aug-100")
    out = {}
    for batch in batches:
        ours = SACAgent(cfg, OBS, ACTION_DIM, seed=0)
        ref = ReferenceAgent(cfg, OBS, ACTION_DIM, seed=0, channels_last=False)
        times = {"ours": [], "reference": []}
        n = max(2, reps if batch < 512 else min(reps, 3))
        for rep in range(n + 1):  # first pair is warm-up; interleaved so contention hits both alike
            t0 = time.perf_counter()
            ours.update(ours_buf.sample(batch, rng))
            t1 = time.perf_counter()
            reference_update(ref, ref_buf, batch, rng)
            t2 = time.perf_counter()
            if rep:
                times["ours"].append(t1 - t0)
                times["reference"].append(t2 - t1)
        med = {k: statistics.median(v) for k, v in times.items()}
        out[str(batch)] = {"ours_ms": round(1000 * med["ours"], 1), "reference_ms": round(1000 * med["reference"], 1),
                           "speedup": round(med["reference"] / med["ours"], 3), "reps": n}
    mem = {"ours_bytes_per_transition": round(ours_buf.nbytes() / ours_buf.capacity, 1),
           "reference_bytes_per_transition": round(ref_buf.nbytes() / len(ref_buf.obs), 1)}
    mem["ratio"] = round(mem["reference_bytes_per_transition"] / mem["ours_bytes_per_transition"], 2)
    # The buffer must also reproduce the reference's stacks exactly (a memory figure is worthless otherwise).
    idx = np.arange(0, 4000, 97)
    b: Batch = ours_buf.gather(idx)
    assert np.array_equal(b.obs, ref_buf.obs[idx]) and np.array_equal(b.next_obs, ref_buf.next_obs[idx])
    return {"update": out, "replay_memory": mem}


def bench_ssl_updates(batch: int, reps: int, rng) -> dict:
    """Full update (sample + augment + SAC + SSL) of SSL agents next to SAC-Aug(100), interleaved."""
    buf, _ = fill(2000, rng)
    agents = {name: SACAgent(load_agent_config(name), OBS, ACTION_DIM, seed=0)
              for name in ("sac-aug-100", "curl", "elo-sac-v3")}
    times: dict[str, list[float]] = {name: [] for name in agents}
    for rep in range(reps + 1):
        for name, agent in agents.items():
            t0 = time.perf_counter()
            agent.update(buf.sample(batch, rng))
            if rep:  # the first round warms up
                times[name].append(time.perf_counter() - t0)
    med = {name: statistics.median(v) for name, v in times.items()}
    base = med["sac-aug-100"]
    return {"batch": batch, "reps": reps,
            **{name: {"ms": round(1000 * t, 1), "vs_sac_aug_100": round(t / base, 2)} for name, t in med.items()}}


def bench_env(steps: int) -> dict:
    out, frames = {}, {}
    for name, fast in (("stock", False), ("fast", True)):
        env = make_env("cheetah-run", seed=0, fast_render=fast)
        obs, _ = env.reset(seed=0)
        for _ in range(5):
            env.step(np.zeros(6, np.float32))
        t0 = time.perf_counter()
        for _ in range(steps):
            obs, *_ = env.step(np.full(6, 0.1, np.float32))
        out[f"{name}_steps_per_s"] = round(steps / (time.perf_counter() - t0), 2)
        frames[name] = obs.astype(np.float32)
    out["speedup"] = round(out["fast_steps_per_s"] / out["stock_steps_per_s"], 2)
    out["mean_abs_pixel_change"] = round(float(np.abs(frames["fast"] - frames["stock"]).mean()), 3)
    out["note"] = "cheetah-run, 100x100, action repeat 4, one render per agent step; pixel change out of 255"
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--batches", type=int, nargs="+", default=[32, 128, 512])
    parser.add_argument("--reps", type=int, default=5)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--env-steps", type=int, default=100)
    parser.add_argument("--ssl-batch", type=int, default=128, help="batch of the SSL update comparison")
    parser.add_argument("--quick", action="store_true", help="batch 32 only, 2 reps, 30 env steps")
    args = parser.parse_args()
    if args.quick:
        args.batches, args.reps, args.env_steps, args.ssl_batch = [32], 2, 30, 32
    torch.set_num_threads(args.threads)
    rng = np.random.default_rng(0)
    result = {"torch": torch.__version__, "threads": args.threads, "device": "cpu"}
    result.update(bench_updates(args.batches, args.reps, rng))
    result["ssl_update"] = bench_ssl_updates(args.ssl_batch, max(2, args.reps - 2), rng)
    result["env"] = bench_env(args.env_steps)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
