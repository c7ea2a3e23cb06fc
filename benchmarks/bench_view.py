"""The control loop's step period with and without a Foxglove viewer connected; prints one JSON object.

The twin stack runs in real time with the learner (small networks, sync updates) and the view; a probe times the
learner's moves on /uarm/move. Phases of --seconds each: no viewer; a viewer (the Foxglove protocol client of the
tests) subscribed to every channel (both cameras, the target's debug image and the mask as JPEG, scene, plots);
no viewer again; a viewer of the cameras, scene and plots only (no debug drawing, no 640x480 transport).
Intervals across an episode reset (longer than 5x the phase median) are left out.

Usage: python benchmarks/bench_view.py [--seconds 30] [--image-rate 5] [--step-period 0]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from ros_nodes import contract  # noqa: E402
from sslrl.view.client import FoxgloveClient  # noqa: E402
from tests.ros.helpers import Probe  # noqa: E402


def _summary(intervals: list[float]) -> dict:
    values = np.asarray(intervals, float)
    if len(values) == 0:
        return {"steps": 0}
    values = values[values < 5 * np.median(values)]  # not across a reset
    return {"steps": int(len(values)), "median_s": round(float(np.median(values)), 4),
            "mean_s": round(float(values.mean()), 4), "p90_s": round(float(np.percentile(values, 90)), 4)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="length of each phase")
    parser.add_argument("--image-rate", type=float, default=5.0, help="the view's JPEG frames/s per stream")
    parser.add_argument("--step-period", type=float, default=0.0, help="learner.step_period_s (0: free-running)")
    args = parser.parse_args(argv)

    logs = Path(tempfile.mkdtemp(prefix="bench-view-"))
    cmd = [sys.executable, "-m", "sslrl", "up", "twin", "--only", "twin,target,calibration,reset,learner", "--view",
           "--view-port", "0", "--quiet", "--log-dir", str(logs), "--set", f"learner.out={logs / 'run'}",
           "--set", "learner.steps=1000000", "--set", "learner.seed_steps=100", "--set", "learner.batch_size=32",
           "--set", "learner.hidden_dim=64", "--set", "learner.episode_steps=100", "--set", "learner.eval_every=0",
           "--set", "learner.image_size=64", "--set", "learner.crop_size=56", "--set", "twin.small_size=64",
           "--set", f"learner.step_period_s={args.step_period}"]
    stack = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.STDOUT,
                             env={**os.environ, "PYTHONUNBUFFERED": "1"})
    probe = Probe("bench_view_probe")
    moves: list[float] = []
    lock = threading.Lock()

    def on_move(_msg) -> None:
        with lock:
            moves.append(time.monotonic())

    probe.node.create_subscription(contract.MOVE.type, contract.MOVE.name, on_move, contract.MOVE.qos_sub)
    result: dict = {"seconds_per_phase": args.seconds, "image_rate_hz": args.image_rate,
                    "step_period_s": args.step_period, "log_dir": str(logs)}
    try:
        deadline = time.monotonic() + 300
        port = None
        while port is None and time.monotonic() < deadline:
            text = (logs / "view.log").read_text() if (logs / "view.log").exists() else ""
            match = re.search(r"listening on ws://127\.0\.0\.1:(\d+)", text)
            port = int(match.group(1)) if match else None
            time.sleep(0.5)
        while len(moves) < 150 and time.monotonic() < deadline:  # past the seed steps: updates are running
            time.sleep(0.5)
        if port is None or len(moves) < 150:
            raise RuntimeError(f"the stack did not start training in 300 s (logs in {logs})")

        def phase() -> list[float]:
            with lock:
                first = len(moves)
            time.sleep(args.seconds)
            with lock:
                return np.diff(moves[first:]).tolist()

        def watched(topics: list[str] | None) -> dict:
            client = FoxgloveClient(f"ws://127.0.0.1:{port}")
            client.wait(lambda: len(client.channels) >= 15, 30, "the view's channels")
            for topic in topics or list(client.channels):
                client.subscribe(topic)
            summary = _summary(phase())
            summary["viewer_received"] = {t: len(m) for t, m in sorted(client.messages.items())}
            client.close()
            return summary

        result["without_viewer"] = _summary(phase())
        result["viewer_all_channels"] = watched(None)
        result["without_viewer_again"] = _summary(phase())
        result["viewer_cameras_scene_plots"] = watched(
            ["/sslrl/obs/top/image", "/sslrl/obs/front/image", "/sslrl/scene", "/sslrl/reward", "/sslrl/distance",
             "/sslrl/step_period", "/sslrl/episode_return", "/sslrl/learner", "/sslrl/driver", "/sslrl/health"])
        base = np.mean([result["without_viewer"]["median_s"], result["without_viewer_again"]["median_s"]])
        for key in ("viewer_all_channels", "viewer_cameras_scene_plots"):
            result[f"{key}_vs_without_median"] = round(float(result[key]["median_s"] / base), 3)
    finally:
        probe.close()
        stack.send_signal(signal.SIGINT)
        try:
            stack.wait(timeout=60)
        except subprocess.TimeoutExpired:
            stack.kill()
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
