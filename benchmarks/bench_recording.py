"""Recording throughput: steps/s written and read back for robot-sized (2 x 100x100 rgb) and DMControl frames.

Usage: python benchmarks/bench_recording.py [--steps 2000]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from sslrl.recording.reader import load_bag
from sslrl.recording.recorder import BagRecorder


def bench(obs_shape: tuple[int, int, int], frame_stack: int, steps: int, compression: str) -> dict[str, float]:
    rng = np.random.default_rng(0)
    # gradient plus noise: compresses like a camera image, not like zeros
    base = np.linspace(0, 200, obs_shape[1] * obs_shape[2]).reshape(obs_shape[1:]).astype(np.uint8)
    frames = [(base + rng.integers(0, 20, obs_shape, dtype=np.uint8)) for _ in range(16)]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bag"
        start = time.perf_counter()
        with BagRecorder(path, obs_shape, frame_stack, 3, compression=compression) as rec:
            rec.on_reset(frames[0], {})
            for i in range(steps):
                rec.on_step(np.zeros(3, np.float32), 0.0, frames[i % 16], False, (i + 1) % 200 == 0,
                            {"tool_position_m": (0.2, 0.0, 0.1), "target_position_m": (0.25, 0.05, 0.0)})
                if (i + 1) % 200 == 0 and i + 1 < steps:
                    rec.on_reset(frames[0], {})
        write_s = time.perf_counter() - start
        size_mb = sum(f.stat().st_size for f in path.glob("*.mcap")) / 2**20
        start = time.perf_counter()
        load_bag(path)
        read_s = time.perf_counter() - start
    return {"write_steps_per_s": steps / write_s, "read_steps_per_s": steps / read_s, "size_mb": size_mb}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--steps", type=int, default=2000)
    args = parser.parse_args()
    for name, shape, stack in [("robot 2x100x100", (6, 100, 100), 1), ("dmc 100x100 x3", (9, 100, 100), 3)]:
        for compression in ("zstd", "none"):
            r = bench(shape, stack, args.steps, compression)
            print(f"{name:16s} {compression:4s}: write {r['write_steps_per_s']:8.0f} steps/s, "
                  f"read {r['read_steps_per_s']:8.0f} steps/s, {r['size_mb']:7.1f} MB")


if __name__ == "__main__":
    main()
