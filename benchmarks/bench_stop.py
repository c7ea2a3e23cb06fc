"""Stop-latency benchmark; prints one JSON object with the distribution of /uarm/stop round trips (ms).

Cases, each with and without CPU-burning processes beside the stack (--burners, default 1):
- idle: the twin node doing nothing;
- pending_pump: a pump call waits behind a slow move of the twin (the single-threaded executor case of issue 13);
- lost_reply: the real uArm driver node against the serial emulator (4.x), a goal waiting on a reply the
  emulator never sends.

Usage: python benchmarks/bench_stop.py [--samples 50] [--burners 1] [--skip idle,lost_reply]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

from ros_nodes import contract  # noqa: E402
from tests.ros.helpers import start, stop  # noqa: E402
from tests.ros.stop_harness import (  # noqa: E402
    ArmProbe,
    cpu_burners,
    lost_reply_latencies,
    pending_pump_latencies,
    summary,
    timed_call,
)


def _idle(arm: ArmProbe, n: int) -> list[float]:
    latencies = []
    for _ in range(n):
        latencies.append(timed_call(arm.stop, contract.STOP.type.Request())[0])
        time.sleep(0.02)
    return latencies


def _twin_cases(samples: int, burners: int, skip: set[str]) -> dict:
    out = {}
    twin = start("-m", "ros_nodes.twin_node", "--ros-args", "-p", "speed_m_per_s:=0.005", "-p", "raw_rate_hz:=0.0",
                 "-p", "small_rate_hz:=2.0")
    arm = ArmProbe("bench_stop")
    try:
        arm.wait_ready()
        for load in (0, burners):
            with cpu_burners(load):
                if "idle" not in skip:
                    out[f"idle/burners={load}"] = summary(_idle(arm, samples))
                if "pending_pump" not in skip:
                    out[f"pending_pump/burners={load}"] = summary(pending_pump_latencies(arm, samples))
    finally:
        arm.close()
        stop(twin)
    return out


def _serial_cases(samples: int, burners: int) -> dict:
    from tests.ros.emulator_process import EmulatorProcess

    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        emulator = EmulatorProcess(Path(tmp) / "uarm")
        driver = start("-m", "ros_nodes.driver_node", "--ros-args", "-p", f"port:={emulator.link}",
                       "-p", "command_timeout_s:=0.3", "-p", "move_timeout_s:=5.0", "-p", "speed_m_per_s:=0.2",
                       "-p", "watchdog_timeout_s:=30.0")
        arm = ArmProbe("bench_stop_serial")
        try:
            arm.wait_ready()
            for load in (0, burners):
                with cpu_burners(load):
                    out[f"lost_reply/burners={load}"] = summary(lost_reply_latencies(arm, emulator, samples))
        finally:
            arm.close()
            stop(driver)
            emulator.stop()
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=50)
    parser.add_argument("--burners", type=int, default=1, help="CPU-burning processes in the loaded runs")
    parser.add_argument("--skip", default="", help="comma-separated cases to skip: idle, pending_pump, lost_reply")
    args = parser.parse_args()
    skip = set(filter(None, args.skip.split(",")))
    os.environ.setdefault("ROS_DOMAIN_ID", str(60 + os.getpid() % 40))
    results = {"cpu_count": os.cpu_count(), "samples": args.samples, "target_p99_ms": 100.0}
    if not {"idle", "pending_pump"} <= skip:
        results.update(_twin_cases(args.samples, args.burners, skip))
    if "lost_reply" not in skip:
        results.update(_serial_cases(args.samples, args.burners))
    print(json.dumps(results, indent=1))


if __name__ == "__main__":
    main()
