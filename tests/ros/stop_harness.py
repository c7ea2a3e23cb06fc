"""Measuring the stop path with real processes: a CPU burner, timed service calls, and the two hard cases of the
issue (a pump call pending behind a move; a move waiting on a lost serial reply). Used by
tests/ros/test_stop_safety.py and benchmarks/bench_stop.py."""

from __future__ import annotations

import contextlib
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import numpy as np
from geometry_msgs.msg import PointStamped

from ros_nodes import contract
from ros_nodes.node_main import raise_priority
from tests.ros.helpers import Probe, wait_for

# Two goals 20 mm apart: at 5 mm/s a move between them takes 4 s, far longer than one measurement. The arm
# starts at the first (the safety geometry's home), so the measurements start with the second.
GOALS = ((0.20, 0.0, 0.13), (0.22, 0.0, 0.13))
ASIDE = (0.20, 0.04, 0.13)  # at least 40 mm from anywhere between the two


@contextlib.contextmanager
def cpu_burners(count: int = 1) -> Iterator[list[subprocess.Popen]]:
    """``count`` processes spinning a core each, for as long as the block runs."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(count)]
    try:
        yield procs
    finally:
        for proc in procs:
            proc.kill()
            proc.wait()


def call_async(client, request):
    done = threading.Event()
    future = client.call_async(request)
    future.add_done_callback(lambda _f: done.set())
    return future, done


def timed_call(client, request, timeout_s: float = 10.0) -> tuple[float, object]:
    t0 = time.perf_counter()
    future, done = call_async(client, request)
    if not done.wait(timeout_s):
        raise AssertionError(f"{client.srv_name} did not answer in {timeout_s} s")
    return time.perf_counter() - t0, future.result()


def summary(latencies_s: list[float]) -> dict[str, float | int]:
    ms = np.asarray(latencies_s) * 1000.0
    return {"n": int(len(ms)), "p50_ms": float(np.percentile(ms, 50)), "p90_ms": float(np.percentile(ms, 90)),
            "p99_ms": float(np.percentile(ms, 99)), "max_ms": float(ms.max()), "mean_ms": float(ms.mean())}


class ArmProbe:
    """A probe node with the arm's clients and subscriptions."""

    def __init__(self, name: str = "stop_probe") -> None:
        # Built in a thread with a larger CPU share (where permitted): its DDS and executor threads inherit it,
        # so on a loaded machine the figures measure the arm node, not this probe waiting for a core.
        made: list[Probe] = []

        def make() -> None:
            raise_priority(-10)
            made.append(Probe(name))

        maker = threading.Thread(target=make)
        maker.start()
        maker.join()
        self.probe = made[0]
        node = self.probe.node
        self.results: list = []
        self.pump_states: list[tuple[float, int]] = []
        self.latches: list = []
        self.statuses: list = []
        node.create_subscription(contract.COMMAND_RESULT.type, contract.COMMAND_RESULT.name, self.results.append,
                                 contract.COMMAND_RESULT.qos_sub)
        node.create_subscription(contract.PUMP_STATUS.type, contract.PUMP_STATUS.name,
                                 lambda m: self.pump_states.append((time.monotonic(), int(m.data))),
                                 contract.PUMP_STATUS.qos_sub)
        node.create_subscription(contract.LATCH.type, contract.LATCH.name, self.latches.append, contract.LATCH.qos_sub)
        node.create_subscription(contract.DRIVER_STATUS.type, contract.DRIVER_STATUS.name, self.statuses.append,
                                 contract.DRIVER_STATUS.qos_sub)
        self.goal_pub = node.create_publisher(contract.GOAL.type, contract.GOAL.name, contract.GOAL.qos_pub)
        self.stop = node.create_client(contract.STOP.type, contract.STOP.name)
        self.estop = node.create_client(contract.ARM_ESTOP.type, contract.ARM_ESTOP.name)
        self.release = node.create_client(contract.ARM_RELEASE.type, contract.ARM_RELEASE.name)
        self.pump = node.create_client(contract.PUMP.type, contract.PUMP.name)

    def wait_ready(self, timeout_s: float = 60.0) -> None:
        wait_for(lambda: self.goal_pub.get_subscription_count() > 0 and self.stop.service_is_ready()
                 and self.estop.service_is_ready() and self.release.service_is_ready() and self.pump.service_is_ready()
                 and self.latches and self.statuses, timeout_s, "the arm node's topics and services")
        # Discovery is per endpoint: until the driver's result publisher has matched this probe, results are
        # lost. A goal to where the arm already is, repeated until its result comes, proves the round trip.
        for _ in range(10):
            try:
                self.result_for(self.send_goal(GOALS[0]), 3.0)
                return
            except AssertionError:
                continue
        raise AssertionError("no goal result reached the probe in 30 s")

    def send_goal(self, xyz) -> str:
        msg = PointStamped()
        msg.header.stamp = self.probe.node.get_clock().now().to_msg()
        msg.header.frame_id = contract.BASE_FRAME
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in xyz)
        self.goal_pub.publish(msg)
        return contract.stamp_to_str(msg.header.stamp)

    def result_for(self, key: str, timeout_s: float = 20.0):
        def find():
            for msg in reversed(self.results):
                if {kv.key: kv.value for kv in msg.values}.get("command_stamp") == key:
                    return msg
            return None

        return wait_for(find, timeout_s, f"the result of goal {key}")

    def far_goal(self) -> tuple[float, float, float]:
        """Of GOALS, the one farther from the last reached position (a stopped move ends near its start)."""
        for msg in reversed(self.results):
            values = {kv.key: kv.value for kv in msg.values}
            if "x" in values:
                here = np.array([float(values[a]) for a in "xyz"])
                return max(GOALS, key=lambda g: float(np.linalg.norm(np.array(g) - here)))
        return GOALS[1]

    def health(self) -> dict[str, str]:
        count = len(self.statuses)
        wait_for(lambda: len(self.statuses) > count, 5, "a fresh driver status")
        return {kv.key: kv.value for kv in self.statuses[-1].status[0].values}

    def close(self) -> None:
        self.probe.close()


def pending_pump_latencies(arm: ArmProbe, n: int) -> list[float]:
    """Stop latency while a pump call waits behind a slow move (the arm node runs at 5 mm/s).

    A sample counts only when the pump call really was pending when the stop came (the stop dropped it); on a
    loaded machine the pump request can reach the node after the stop, and then it is rightly executed."""
    latencies = []
    for _ in range(3 * n):
        key = arm.send_goal(arm.far_goal())
        time.sleep(0.3)  # the worker takes the goal; the pump call below then waits behind it
        pump_future, pump_done = call_async(arm.pump, contract.PUMP.type.Request(data=True))
        time.sleep(0.2)
        elapsed, reply = timed_call(arm.stop, contract.STOP.type.Request())
        assert reply.success, reply.message
        assert pump_done.wait(10), "the pending pump call was not answered after the stop"
        result = arm.result_for(key)
        assert not result.message.startswith("done"), result.message
        pump_reply = pump_future.result()
        if pump_reply.success:  # it arrived after the stop: not a pending call; switch it off again
            assert timed_call(arm.pump, contract.PUMP.type.Request(data=False))[1].success
            continue
        assert pump_reply.message.startswith("dropped"), pump_reply.message
        latencies.append(elapsed)
        if len(latencies) == n:
            return latencies
    raise AssertionError(f"only {len(latencies)} of {3 * n} pump calls were still pending when the stop came")


def lost_reply_latencies(arm: ArmProbe, emulator, n: int) -> list[float]:
    """Stop latency while a goal waits for a serial reply that never comes (the emulator, an
    ``tests.ros.emulator_process.EmulatorProcess``, loses every reply from the goal until the stop answered)."""
    latencies = []
    for _ in range(n):
        emulator.lose_replies()
        key = arm.send_goal(arm.far_goal())
        time.sleep(0.4)  # the goal is on the wire; its reply is lost, the driver waits for it
        elapsed, reply = timed_call(arm.stop, contract.STOP.type.Request())
        emulator.clean()
        assert reply.success, reply.message
        latencies.append(elapsed)
        result = arm.result_for(key)
        assert not result.message.startswith("done"), result.message
        # The stop's own replies may have been lost too: a stop the arm never confirmed latches the arm.
        if arm.latches and arm.latches[-1].level != arm.latches[-1].OK:
            timed_call(arm.release, contract.ARM_RELEASE.type.Request())
        wait_for(lambda: arm.latches[-1].level == arm.latches[-1].OK, 10, "the latch released")
        # With its replies lost, the stop may not be confirmed: the driver re-stops before its next move. A
        # goal on a clean line settles that, so the next measurement starts with a move on the wire again.
        for _ in range(3):
            if arm.result_for(arm.send_goal(arm.far_goal())).level == 0:
                break
    return latencies
