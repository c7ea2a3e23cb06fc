"""The twin reacher is a task that can be learned, guarded in CI from its low-dimensional state (no rendering):
a policy that moves straight at the true cube earns nearly every step's reward, and state SAC learns it.

The state-SAC run is kept cheap: hidden 128, batch 128, lr 1e-3, two evaluation episodes every 1k steps once the seed
steps are over, and a stop as soon as the threshold is met. It drives the agent through the workspace's verbs
(``sslrl_core.protocols.Agent``) without the workspace's logs and checkpoints. The agent scales its inputs from
the state space's bounds onto [-1, 1] (``sslrl_core.state_sac.BoundsScaler``): unscaled, state SAC needed 9k steps
or more (below). ``benchmarks/bench_learning.py --budget state`` makes the same claim with the same setting.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from sim_twin.reacher_env import make_env
from sslrl_core.agents import build_agent
from sslrl_core.config import load_agent_config

SEED = 0
SEED_STEPS = 1000
EVAL_EVERY = 1000
MAX_STEPS = 8000
THRESHOLD = 150.0
# Measured (2026-12-23, one thread, two evaluation episodes every 1k steps, this loop; inputs scaled from the state
# space's bounds, the agent's default on the twin). Hidden 128, batch 128, lr 1e-3 (this setting), first evaluation
# >= 150: seed 0 at 5k (194.0; 45 s of CPU), seed 1 at 6k (193.5), seed 2 at 5k (194.0), seed 3 at 5k (189.0),
# seed 4 at 4k (192.5); 9-10 s of CPU per 1k steps of updates. Slower settings, same loop:
#   hidden 256, batch 256, lr 1e-3: seeds 0-3 at 5k, 4k, 5k, 6k (about 2.5x the CPU);
#   hidden 256, batch 256, lr 3e-4: seeds 1 and 2 at 5k, seed 0 at 9k, seed 3 not by 8k (0.8);
#   unscaled inputs, hidden 256, batch 256, lr 3e-4, seed 0: 9k; batch 512, lr 1e-3: 106.4 at 10k.
STATE_SAC_SETTING = {"hidden_dim": 128, "batch_size": 128, "actor_lr": 1e-3, "critic_lr": 1e-3, "alpha_lr": 1e-3}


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


@pytest.mark.slow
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
