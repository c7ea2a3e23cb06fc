"""Running stacks and nodes as real processes, and waiting on ROS conditions with timeouts."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from ros_nodes import contract
from ros_nodes.compressed_images import decode_jpeg
from ros_nodes.images import from_msg

ROOT = Path(__file__).resolve().parents[2]

# Small, fast settings for the twin stack: fast physics, tiny networks, 20-step episodes.
FAST_STACK = [
    "--set", "twin.real_time=false", "--set", "learner.seed_steps=30", "--set", "learner.batch_size=8",
    "--set", "learner.hidden_dim=32", "--set", "learner.episode_steps=20", "--set", "learner.eval_every=0",
    "--set", "learner.eval_episodes=1", "--set", "learner.image_size=48", "--set", "learner.crop_size=40",
    "--set", "twin.small_size=48",
]


def stack_env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("MUJOCO_GL", "egl")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def sslrl(*args: str, timeout: float = 300, **kwargs) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sslrl", *args], capture_output=True, text=True, timeout=timeout,
                          env=stack_env(), cwd=ROOT, **kwargs)


def start(*cmd: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, *cmd], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            env=stack_env(), cwd=ROOT)


def stop(proc: subprocess.Popen, timeout: float = 20) -> str:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        out, _ = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out or ""


def wait_for(predicate, timeout: float, what: str, poll: float = 0.05):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


class Probe:
    """An rclpy node in its own context, spinning in a thread, for tests to publish and listen."""

    def __init__(self, name: str = "test_probe") -> None:
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def close(self) -> None:
        self.executor.shutdown()
        self.thread.join(timeout=5)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def assert_jpeg_of_raw(jpeg: list, raw: list, max_per_s: float) -> None:
    """Each CompressedImage is a JPEG of the raw frame with its stamp, within JPEG error, at most max_per_s."""
    by_stamp = {contract.stamp_to_ns(m.header.stamp): m for m in raw}
    matched = [(j, by_stamp[contract.stamp_to_ns(j.header.stamp)]) for j in jpeg
               if contract.stamp_to_ns(j.header.stamp) in by_stamp]
    assert matched, "no JPEG frame has a raw frame's stamp"
    for compressed, original in matched:
        assert compressed.format == "jpeg" and bytes(compressed.data[:2]) == b"\xff\xd8"  # a JPEG's SOI marker
        decoded, frame = decode_jpeg(compressed).astype(float), from_msg(original).astype(float)
        assert decoded.shape == frame.shape
        mse = np.mean((decoded - frame) ** 2)
        assert 10 * np.log10(255**2 / max(mse, 1e-9)) > 30, mse  # quality 80: well over 30 dB PSNR
        assert len(compressed.data) < 0.5 * len(original.data)
    stamps = sorted(contract.stamp_to_ns(j.header.stamp) for j in jpeg)
    if len(stamps) >= 3:
        assert (stamps[-1] - stamps[0]) / 1e9 >= (len(stamps) - 1) / max_per_s * 0.8, "JPEG faster than its rate"
