"""Rainbow cost on this machine: Atari env steps per second and one update at batch 32 (84 x 84, 4 frames).

    python benchmarks/bench_rainbow.py [--presets eff-rainbow rainbow-byol ...] [--updates 20] [--device cpu]

Prints one JSON line per measurement: the env's agent steps/s (frameskip 4, random actions) and, per preset,
the median wall time of ``RainbowAgent.train_step`` on a replay filled with real frames.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time

import numpy as np
import torch

from sslrl.atari import make_env
from sslrl_core.config import load_agent_config
from sslrl_core.rainbow.agent import RainbowAgent


def bench_env(game: str, steps: int) -> dict[str, float]:
    env = make_env(game, seed=0)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    start = time.perf_counter()
    for _ in range(steps):
        _, _, terminated, truncated, _ = env.step(int(rng.integers(env.action_space.n)))
        if terminated or truncated:
            env.reset()
    elapsed = time.perf_counter() - start
    return {"what": "env", "game": game, "agent_steps_per_s": steps / elapsed, "frames_per_s": 4 * steps / elapsed}


def bench_update(preset: str, game: str, updates: int, device: str) -> dict[str, float]:
    env = make_env(game, seed=0)
    cfg = load_agent_config(preset)
    agent = RainbowAgent(cfg, env.observation_space.shape, env.action_space.n, device, num_frames=4, seed=0)
    replay = agent.make_replay(5000)
    rng = np.random.default_rng(0)
    obs, _ = env.reset(seed=0)
    replay.add_reset(obs)
    for _ in range(2000):
        action = agent.random_action(rng)
        obs, reward, terminated, truncated, _ = env.step(action)
        replay.add(action, reward, obs, terminated, truncated)
        if terminated or truncated:
            obs, _ = env.reset()
            replay.add_reset(obs)
    times = []
    for step in range(updates + 3):
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        start = time.perf_counter()
        agent.train_step(replay, rng, step)
        if device.startswith("cuda"):
            torch.cuda.synchronize()
        times.append(time.perf_counter() - start)
    steady = times[3:]  # the first updates pay for allocation and kernel selection
    return {"what": "update", "preset": preset, "device": device, "batch": cfg.batch_size,
            "median_ms": 1000 * statistics.median(steady), "min_ms": 1000 * min(steady)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--game", default="pong")
    parser.add_argument("--env-steps", type=int, default=2000)
    parser.add_argument("--presets", nargs="+", default=["eff-rainbow", "rainbow-byol", "rainbow-ae", "elo-rainbow"])
    parser.add_argument("--updates", type=int, default=20)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: torch's default)")
    args = parser.parse_args()
    if args.threads:
        torch.set_num_threads(args.threads)
    print(json.dumps(bench_env(args.game, args.env_steps)), flush=True)
    for preset in args.presets:
        print(json.dumps(bench_update(preset, args.game, args.updates, args.device)), flush=True)


if __name__ == "__main__":
    main()
