"""Twin throughput: env steps/s with fast vs stock render settings, and native 640x480 renders/s.

Prints one JSON object. Pinned to one CPU core where the OS allows it (os.sched_setaffinity).
Usage: MUJOCO_GL=egl python benchmarks/bench_twin.py [--steps 150] [--renders 20]
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from sim_twin import TwinConfig, UArmTwin  # noqa: E402
from sim_twin.reacher_env import make_env  # noqa: E402


def pin_to_one_core() -> int | None:
    if not hasattr(os, "sched_setaffinity"):
        return None
    core = sorted(os.sched_getaffinity(0))[-1]
    os.sched_setaffinity(0, {core})
    return core


def env_steps_per_second(fast_render: bool, steps: int) -> float:
    env = make_env(seed=0, fast_render=fast_render)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 3)).astype(np.float32)
    env.reset(seed=0)
    env.step(actions[0])  # warm-up: renderer contexts are created on first use
    start = time.perf_counter()
    for action in actions:
        _, _, _, truncated, _ = env.step(action)
        if truncated:
            env.reset()
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed


def native_renders_per_second(fast_render: bool, renders: int) -> float:
    twin = UArmTwin(TwinConfig(fast_render=fast_render))
    for camera in twin.camera_names:
        twin.render(camera)
    start = time.perf_counter()
    for _ in range(renders):
        for camera in twin.camera_names:
            twin.render(camera, 640, 480)
    elapsed = time.perf_counter() - start
    twin.close()
    return renders * len(twin.camera_names) / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=150)
    parser.add_argument("--renders", type=int, default=20)
    args = parser.parse_args()
    core = pin_to_one_core()
    fast = env_steps_per_second(True, args.steps)
    stock = env_steps_per_second(False, max(20, args.steps // 5))
    result = {
        "pinned_core": core,
        "env_steps_per_s_fast": round(fast, 2),
        "env_steps_per_s_stock": round(stock, 2),
        "fast_over_stock": round(fast / stock, 2),
        "native_640x480_renders_per_s_fast": round(native_renders_per_second(True, args.renders), 2),
        "native_640x480_renders_per_s_stock": round(
            native_renders_per_second(False, max(5, args.renders // 4)), 2
        ),
        "note": "env step = bounded move (physics), both cameras at 100x100, reward; a render = one camera",
    }
    print(json.dumps(result))


if __name__ == "__main__":
    main()
