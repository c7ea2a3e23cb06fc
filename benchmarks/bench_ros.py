"""ROS stack benchmark; prints one JSON object.

- step overhead: the topic-based env (twin node + target + reset over Fast DDS) against the in-process twin
  env, both at 100x100 with fast physics, per step;
- two 640x480 camera streams at 30 Hz for --stream-seconds (default 60): frames published vs received;
- control period with updates at batch 128: the learner in async mode (updates in another process) and in
  sync mode, against --period (default 0.2 s).

Usage: python benchmarks/bench_ros.py [--steps 200] [--stream-seconds 60] [--period 0.2] [--skip ...]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(40 + os.getpid() % 50))
os.environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(ROOT / "config/ros/fastdds_localhost.xml"))

from ros_nodes import contract  # noqa: E402
from ros_nodes.images import from_msg  # noqa: E402


def _start(*args: str, log: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    return subprocess.Popen([sys.executable, *args], stdout=open(log, "w"), stderr=subprocess.STDOUT,  # noqa: SIM115
                            env=env, cwd=ROOT)


def _stop(procs) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(2)
    for p in procs:
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()


def bench_step_overhead(steps: int, tmp: Path) -> dict:
    from ros_nodes.ros_env import RosReacherEnv
    from sim_twin.reacher_env import make_env

    env = make_env("reacher", seed=0, image_size=100, fast_render=True)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for _ in range(steps):
        env.step(rng.uniform(-1, 1, 3).astype(np.float32))
    inproc_ms = 1000 * (time.perf_counter() - t0) / steps
    env.close()

    common = ["--ros-args", "-p", "real_time:=false", "-p", "raw_rate_hz:=2.0", "-p", "small_rate_hz:=5.0"]
    procs = [_start("-m", "ros_nodes.twin_node", *common, log=tmp / "twin.log"),
             _start("-m", "ros_nodes.target_node", log=tmp / "target.log"),
             _start("-m", "ros_nodes.calibration_node", "--ros-args", "-p", "prefix:=twin", log=tmp / "cal.log"),
             _start("-m", "ros_nodes.reset_node", log=tmp / "reset.log")]
    try:
        ros_env = RosReacherEnv(image_size=100, episode_steps=steps + 1)
        ros_env.reset()
        for _ in range(5):
            ros_env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        t0 = time.perf_counter()
        for _ in range(steps):
            ros_env.step(rng.uniform(-1, 1, 3).astype(np.float32))
        ros_ms = 1000 * (time.perf_counter() - t0) / steps
        ros_env.close()
    finally:
        _stop(procs)
    return {"inprocess_ms_per_step": round(inproc_ms, 2), "topics_ms_per_step": round(ros_ms, 2),
            "overhead_ms_per_step": round(ros_ms - inproc_ms, 2), "steps": steps}


def _video(path: Path, frames: int = 90) -> None:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (640, 480))
    rng = np.random.default_rng(0)
    for i in range(frames):
        writer.write(rng.integers(0, 256, (480, 640, 3), dtype=np.uint8) // 4 + i)
    writer.release()


def bench_streams(seconds: float, tmp: Path) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    procs = []
    for camera in contract.CAMERAS:
        video = tmp / f"{camera}.avi"
        _video(video)
        procs.append(_start("-m", "ros_nodes.camera_node", "--ros-args", "-r", f"__node:={camera}_camera",
                            "-p", f"camera:={camera}", "-p", f"device:={video}", "-p", "fps:=30.0",
                            log=tmp / f"{camera}_camera.log"))
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("stream_probe", context=context)
    received = {c: 0 for c in contract.CAMERAS}
    stamps: dict[str, list[int]] = {c: [] for c in contract.CAMERAS}
    sizes = set()
    counting = [False]

    def on_image(msg, camera):
        received[camera] += 1
        sizes.add(from_msg(msg).shape)
        if counting[0]:
            stamps[camera].append(contract.stamp_to_ns(msg.header.stamp))

    for camera in contract.CAMERAS:
        topic = contract.image_raw(camera)
        node.create_subscription(topic.type, topic.name, lambda m, c=camera: on_image(m, c), topic.qos_sub)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + 30
    while min(received.values()) == 0 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    for c in received:  # count from here
        received[c] = 0
    counting[0] = True
    window_start_ns = time.time_ns()
    start = time.monotonic()
    while time.monotonic() - start < seconds:
        executor.spin_once(timeout_sec=0.01)
    _stop(procs)  # stops publishing; drain what is in flight
    end = time.monotonic() + 2
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    executor.shutdown()
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    published = {}
    for camera in contract.CAMERAS:
        text = (tmp / f"{camera}_camera.log").read_text()
        match = re.search(r"published (\d+) frames", text)
        published[camera] = int(match.group(1)) if match else None
    # Each published frame has its capture stamp; a hole of more than 1.5 frame periods between consecutive
    # received stamps is a frame that was published (the grabber paces the file at 30 Hz) but not received.
    missing = {}
    for camera, values in stamps.items():
        inside = np.sort(np.asarray([v for v in values if v >= window_start_ns], dtype=np.int64))
        gaps = np.diff(inside) / 1e9
        missing[camera] = int(np.sum(np.maximum(np.round(gaps * 30.0) - 1, 0)[gaps > 1.5 / 30.0]))
    return {"seconds": seconds, "received": received, "published_total_incl_warmup": published,
            "received_rate_hz": {c: round(n / seconds, 2) for c, n in received.items()},
            "missing_frames_from_stamp_gaps": missing, "max_gap_s": {c: round(float(np.max(np.diff(np.sort(
                [v for v in s if v >= window_start_ns]))) / 1e9), 4) if len(s) > 2 else None
                for c, s in stamps.items()}, "frame_shapes": sorted(str(s) for s in sizes)}


def bench_period(period: float, tmp: Path) -> dict:
    out = {}
    for mode in ("async", "sync"):
        log_dir = tmp / f"stack-{mode}"
        cmd = [sys.executable, "-m", "sslrl", "up", "twin", "--quiet", "--log-dir", str(log_dir),
               "--set", "twin.real_time=false", "--set", f"learner.mode={mode}", "--set", "learner.batch_size=128",
               "--set", f"learner.step_period_s={period}", "--set", "learner.seed_steps=20",
               "--set", "learner.steps=120", "--set", "learner.episode_steps=60", "--set", "learner.eval_every=0",
               "--set", "learner.eval_episodes=1", "--set", f"learner.out={tmp / ('run-' + mode)}",
               "--set", "learner.checkpoint_every=100000"]
        subprocess.run(cmd, capture_output=True, text=True, timeout=1800, cwd=ROOT)
        text = (log_dir / "learner.log").read_text()
        summary = json.loads([line for line in text.splitlines() if line.startswith("{")][-1])
        stats = summary["env_stats"]
        out[mode] = {"step_period_median_s": stats.get("step_period_median_s"), "late_steps": stats["late_steps"],
                     "steps": stats["steps"]}
    out["setting_s"] = period
    med = out["async"]["step_period_median_s"]
    out["async_within_10_percent"] = med is not None and abs(med - period) <= 0.1 * period
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=200)
    parser.add_argument("--stream-seconds", type=float, default=60.0)
    parser.add_argument("--period", type=float, default=0.2)
    parser.add_argument("--skip", nargs="*", default=[], choices=["steps", "streams", "period"])
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="bench-ros-"))
    result = {}
    if "steps" not in args.skip:
        result["step_overhead"] = bench_step_overhead(args.steps, tmp)
    if "streams" not in args.skip:
        result["streams_640x480_30hz"] = bench_streams(args.stream_seconds, tmp)
    if "period" not in args.skip:
        result["control_period_batch128"] = bench_period(args.period, tmp)
    print(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
