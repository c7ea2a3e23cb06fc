"""The control loop's step period with and without a Foxglove viewer connected; prints one JSON object.

The twin stack runs in real time with the learner (small networks, sync updates) and the view; a probe times the
learner's moves on /uarm/move. Phases of --seconds each: no viewer; a viewer (the Foxglove protocol client of the
tests) subscribed to every channel (both cameras, the target's debug image and the mask as JPEG, scene, plots);
no viewer again; a viewer of the cameras, scene and plots only (no debug drawing, no 640x480 transport).
Intervals across an episode reset (longer than 5x the phase median) are left out.

Then the churn: --churn-cycles viewers one after another (connect, subscribe to every channel, receive, close) and
--churn-crowd at once, while the learner trains; it reports the view's deaths (its process changing, restarts in
view.log), the view's resident memory before and after, and the learner's moves during the churn.

Usage: python benchmarks/bench_view.py [--seconds 30] [--image-rate 5] [--step-period 0] [--churn-cycles 200]
       [--churn-crowd 20] [--churn-only]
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


def _view_pid(stack_pid: int) -> int | None:
    for entry in Path("/proc").iterdir():
        try:
            if entry.name.isdigit() and b"sslrl.view.node" in (entry / "cmdline").read_bytes().split(b"\0") and \
                    int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1]) == stack_pid:
                return int(entry.name)
        except OSError:
            continue
    return None


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return round(int(line.split()[1]) / 1024, 1)
    raise RuntimeError(f"no VmRSS for pid {pid}")


def _one_viewer(url: str) -> None:
    client = FoxgloveClient(url)
    try:
        client.wait(lambda: len(client.channels) >= 15, 30, "the view's channels")
        for topic in list(client.channels):
            client.subscribe(topic)
        client.wait(lambda: any(client.messages.values()), 30, "a message")
    finally:
        client.close()


def churn(url: str, stack_pid: int, logs: Path, cycles: int, crowd: int) -> dict:
    """Viewers coming and going; the view's deaths and its memory before and after."""
    pid = _view_pid(stack_pid)
    rss_before = _rss_mb(pid)
    errors: list[str] = []
    t0 = time.monotonic()
    for _ in range(cycles):
        try:
            _one_viewer(url)
        except Exception as exc:  # a failed viewer is counted, the churn goes on
            errors.append(f"{type(exc).__name__}: {exc}")
    cycles_s = time.monotonic() - t0

    def one() -> None:
        try:
            _one_viewer(url)
        except Exception as exc:
            errors.append(f"{type(exc).__name__}: {exc}")

    threads = [threading.Thread(target=one) for _ in range(crowd)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=120)
    time.sleep(2.0)  # the view's last unsubscriptions and frees
    now = _view_pid(stack_pid)
    restarts = (logs / "view.log").read_text().count("restarted ---")
    return {"cycles": cycles, "crowd": crowd, "cycles_s": round(cycles_s, 1), "viewer_errors": len(errors),
            "first_errors": errors[:3], "view_deaths": restarts + (1 if now is None else 0),
            "view_pid_unchanged": now == pid, "view_rss_mb_before": rss_before,
            "view_rss_mb_after": _rss_mb(now) if now else None}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=30.0, help="length of each phase")
    parser.add_argument("--image-rate", type=float, default=5.0, help="the view's JPEG frames/s per stream")
    parser.add_argument("--step-period", type=float, default=0.0, help="learner.step_period_s (0: free-running)")
    parser.add_argument("--churn-cycles", type=int, default=200, help="viewers coming and going one by one")
    parser.add_argument("--churn-crowd", type=int, default=20, help="viewers coming and going at once")
    parser.add_argument("--churn-only", action="store_true",
                        help="skip the step-period phases (and churn as soon as the view listens)")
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
        needed = 0 if args.churn_only else 150  # past the seed steps: updates are running
        while len(moves) < needed and time.monotonic() < deadline:
            time.sleep(0.5)
        if port is None or len(moves) < needed:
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

        if not args.churn_only:
            result["without_viewer"] = _summary(phase())
            result["viewer_all_channels"] = watched(None)
            result["without_viewer_again"] = _summary(phase())
            result["viewer_cameras_scene_plots"] = watched(
                ["/sslrl/obs/top/image", "/sslrl/obs/front/image", "/sslrl/scene", "/sslrl/reward",
                 "/sslrl/distance", "/sslrl/step_period", "/sslrl/episode_return", "/sslrl/learner", "/sslrl/driver",
                 "/sslrl/health"])
            base = np.mean([result["without_viewer"]["median_s"], result["without_viewer_again"]["median_s"]])
            for key in ("viewer_all_channels", "viewer_cameras_scene_plots"):
                result[f"{key}_vs_without_median"] = round(float(result[key]["median_s"] / base), 3)
        with lock:
            moves_before = len(moves)
        result["churn"] = churn(f"ws://127.0.0.1:{port}", stack.pid, logs, args.churn_cycles, args.churn_crowd)
        with lock:
            result["churn"]["learner_moves_during"] = len(moves) - moves_before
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
