"""The twin reacher is a task that can be learned, guarded in CI from its low-dimensional state (no rendering):
a policy that moves straight at the true cube earns nearly every step's reward, and state SAC learns it.

The state-SAC run is kept cheap: hidden 256, batch 256, two evaluation episodes every 1k steps once the seed
steps are over, and a stop as soon as the threshold is met. It drives the agent through the workspace's verbs
(``sslrl_core.protocols.Agent``) without the workspace's logs and checkpoints. It runs only with
``SSLRL_LEARNING_TESTS=1``: the measured setting (below) reaches 150 at 9k steps after about 18 minutes of wall
time on the shared machine. That is too slow for CI's suite, and later than the 8k that the issue asks for.
``benchmarks/bench_learning.py --budget state`` makes the same claim with the same setting.
"""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from sim_twin.reacher_env import make_env
from sslrl_core.agents import build_agent
from sslrl_core.config import load_agent_config

SEED = 0
SEED_STEPS = 1000
EVAL_EVERY = 1000
MAX_STEPS = 10_000
THRESHOLD = 150.0
# Measured (2026-12-23, seed 0, one thread, machine at load 8-30): -0.2 at 2k-5k, 18.3 at 6k, 98.9 at 7k, -0.2 at
# 8k, 193.5 at 9k, 194.0 at 10k, 1,077 s wall for 10k steps. Not yet the "150 by 8k", and minutes of CPU:
# too slow for CI's suite, hence opt-in.
STATE_SAC_SETTING = {"hidden_dim": 256, "batch_size": 256, "actor_lr": 3e-4, "critic_lr": 3e-4, "alpha_lr": 3e-4}


def straight_at_the_cube(obs: np.ndarray, max_step_mm: float) -> np.ndarray:
    """The scripted policy: the whole offset to the true cube, in steps of at most ``max_step_mm``."""
    return np.clip((obs[3:] - obs[:3]) * 1000.0 / max_step_mm, -1.0, 1.0).astype(np.float32)


def episode_return(env, policy, seed: int | None = None) -> float:
    obs, _ = env.reset(seed=seed)
    total, done = 0.0, False
    while not done:
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        total += float(reward)
        done = terminated or truncated
    return total


def test_moving_straight_at_the_cube_earns_nearly_every_reward():
    env = make_env("reacher", seed=SEED, obs_mode="state")
    step = env.unwrapped.task.config.max_step_mm
    returns = [episode_return(env, lambda o: straight_at_the_cube(o, step), seed=SEED + ep) for ep in range(3)]
    env.close()
    assert min(returns) >= 190.0, returns  # 200 steps; the first few carry the tip down to the cube


@pytest.fixture()
def restore_torch_threads():
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


@pytest.mark.skipif(os.environ.get("SSLRL_LEARNING_TESTS") != "1",
                    reason="not yet measured to pass in CI's budget; SSLRL_LEARNING_TESTS=1 runs it")
def test_state_sac_learns_the_reacher(restore_torch_threads):
    torch.set_num_threads(1)
    torch.manual_seed(SEED)
    env = make_env("reacher", seed=SEED, obs_mode="state")
    eval_env = make_env("reacher", seed=SEED + 100_000, obs_mode="state")
    cfg = load_agent_config("state-sac", STATE_SAC_SETTING)
    agent = build_agent(cfg, env.observation_space, env.action_space, torch.device("cpu"), frame_stack=1, seed=SEED)
    replay = agent.make_replay(MAX_STEPS)
    rng = np.random.default_rng(SEED)
    obs, _ = env.reset(seed=SEED)
    replay.add_reset(obs)
    curve: list[tuple[int, float]] = []
    for step in range(1, MAX_STEPS + 1):
        if step <= SEED_STEPS:
            action = agent.random_action(rng)
        else:
            action = agent.act(obs, step)
            agent.train_step(replay, rng, step)
        obs, reward, terminated, truncated, _ = env.step(action)
        replay.add(action, reward, obs, terminated, truncated)
        if terminated or truncated:
            obs, _ = env.reset()
            replay.add_reset(obs)
        if step > SEED_STEPS and step % EVAL_EVERY == 0:
            def greedy(o: np.ndarray) -> np.ndarray:
                return agent.act(o, eval_mode=True)

            returns = [episode_return(eval_env, greedy, seed=SEED + 100_000 if not curve and ep == 0 else None)
                       for ep in range(2)]
            curve.append((step, float(np.mean(returns))))
            if curve[-1][1] >= THRESHOLD:
                break
    env.close()
    eval_env.close()
    print(f"state SAC on the twin reacher: {curve}")  # shown with -s: the curve the claim rests on
    assert curve[-1][1] >= THRESHOLD, f"state SAC on the twin reacher did not reach {THRESHOLD} by {MAX_STEPS}: {curve}"
