"""The launcher's emergency stop: /estop halts the twin arm within one control period, latches it (moves and
pump-on refused until /resume), pauses the learner, and /resume lets both go on.

Deterministic under load: the stop is served by the arm node's own safety thread (never behind its executor),
the launcher waits for the arm's e-stop service to be discovered, and the move is known to be running (its
worker took it) before the stop is sent."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, Vector3Stamped

from ros_nodes import contract
from ros_nodes.ros_env import RosReacherEnv
from tests.ros.helpers import Probe, start, stop, wait_for

CONTROL_PERIOD_S = 0.1
TRANSPORT_S = 0.4  # two localhost service hops (probe -> launcher -> arm), the result back, and CI load


def _call(probe: Probe, client, request, timeout: float = 10.0):
    done = threading.Event()
    future = client.call_async(request)
    future.add_done_callback(lambda _f: done.set())
    assert done.wait(timeout), f"{client.srv_name} did not answer"
    return future.result()


@pytest.mark.slow
def test_estop_halts_the_twin_arm_within_one_control_period_and_pauses_the_learner(tmp_path):
    stack = start("-m", "sslrl", "up", "twin", "--only", "twin", "--quiet", "--log-dir", str(tmp_path),
                  "--set", "twin.speed_m_per_s=0.005", "--set", "twin.watchdog_timeout_s=10.0",
                  "--set", "twin.raw_rate_hz=0.0", "--set", "twin.small_rate_hz=2.0")
    env = RosReacherEnv(node_name="learner", step_timeout_s=0.5)
    probe = Probe("estop_probe")
    try:
        poses, results = [], []
        probe.node.create_subscription(contract.POSE.type, contract.POSE.name,
                                       lambda m: poses.append((time.monotonic(), m.point.x)), contract.POSE.qos_sub)
        probe.node.create_subscription(contract.COMMAND_RESULT.type, contract.COMMAND_RESULT.name,
                                       lambda m: results.append((time.monotonic(), m)), contract.COMMAND_RESULT.qos_sub)
        frames = []  # the twin's first render (GL set-up holds its world lock for a while) must be behind us
        small = contract.image_small("top")
        probe.node.create_subscription(small.type, small.name, frames.append, small.qos_sub)
        moves = []
        probe.node.create_subscription(contract.MOVE.type, contract.MOVE.name, moves.append, contract.MOVE.qos_sub)
        pub = probe.node.create_publisher(contract.MOVE.type, contract.MOVE.name, contract.MOVE.qos_pub)
        latches = []
        probe.node.create_subscription(contract.LATCH.type, contract.LATCH.name, latches.append, contract.LATCH.qos_sub)
        estop = probe.node.create_client(contract.ESTOP.type, contract.ESTOP.name)
        resume = probe.node.create_client(contract.RESUME.type, contract.RESUME.name)
        pump = probe.node.create_client(contract.PUMP.type, contract.PUMP.name)
        goal_pub = probe.node.create_publisher(contract.GOAL.type, contract.GOAL.name, contract.GOAL.qos_pub)
        wait_for(lambda: pub.get_subscription_count() > 0 and poses and frames and latches and estop.service_is_ready()
                 and resume.service_is_ready() and pump.service_is_ready() and env.latched is False
                 and env.reset_client is not None, 60, "the twin node, the launcher's /estop and /resume, the latch")
        assert latches[-1].level == latches[-1].OK
        # The launcher discovers the arm's services on its own schedule (discovery can take ~3 s): /resume, which
        # changes nothing here, answers "arm: ..." only once the launcher reaches the arm, and so the stop too.
        # The same holds for the learner's pause service: "learner: not running" until the launcher discovered it.
        def launcher_reaches_both() -> bool:
            message = _call(probe, resume, contract.RESUME.type.Request()).message
            return "did not answer" not in message and "learner: not running" not in message

        wait_for(launcher_reaches_both, 30, "the launcher to reach the arm's and the learner's services")
        start_x = poses[-1][1]
        msg = Vector3Stamped()
        msg.header.stamp = probe.node.get_clock().now().to_msg()
        msg.vector.x = 0.015  # 15 mm at 5 mm/s: a 3 s move
        t_sent = time.monotonic()
        pub.publish(msg)
        # Idle poses come at 10 Hz; while a move runs none come. A gap alone could be a loaded machine, so the
        # move must also have had a second to start (it runs 3 s, so it is still running then).
        wait_for(lambda: time.monotonic() - poses[-1][0] > 0.3 and time.monotonic() - t_sent > 1.0, 10,
                 "the move to start")
        t_stop = time.monotonic()
        reply = _call(probe, estop, contract.ESTOP.type.Request())
        assert reply.success, reply.message
        assert "learner paused" in reply.message and "EMERGENCY STOP ENGAGED" in reply.message, reply.message
        t_result, result = wait_for(lambda: results[-1] if results else None, 5, "the stopped move's result")
        assert result.message.startswith("interrupted"), result.message  # a stopped move is never "done"
        assert result.level == result.WARN
        assert t_result - t_stop < CONTROL_PERIOD_S + TRANSPORT_S, f"stopped after {t_result - t_stop:.3f} s"
        stopped_x = float({kv.key: kv.value for kv in result.values}["x"])
        assert 0.0 < stopped_x - start_x < 0.012
        seen = len(poses)
        wait_for(lambda: len(poses) >= seen + 3, 5, "idle poses after the stop")
        assert np.allclose([x for _, x in poses[seen:]], stopped_x, atol=1e-4)  # a stopped arm stays put

        # Latched: the latch topic says so, goals and pump-on are refused with the latch's reason.
        wait_for(lambda: latches[-1].level == latches[-1].ERROR, 5, "the latch to show engaged")
        before = len(results)
        goal = PointStamped()
        goal.header.stamp = probe.node.get_clock().now().to_msg()
        goal.point.x, goal.point.y, goal.point.z = 0.2, 0.0, 0.1
        goal_pub.publish(goal)
        refused = wait_for(lambda: results[-1][1] if len(results) > before else None, 10, "the goal's result")
        assert refused.level == refused.ERROR and "EMERGENCY STOP ENGAGED" in refused.message, refused.message
        pump_reply = _call(probe, pump, contract.PUMP.type.Request(data=True))
        assert not pump_reply.success and "EMERGENCY STOP ENGAGED" in pump_reply.message

        # The learner is paused and sees the latch: its step sends no move until resumed.
        assert env.paused
        wait_for(lambda: env.latched, 5, "the learner to see the latch")
        n_moves = len(moves)
        stepper = threading.Thread(target=_step_quietly, args=(env,), daemon=True)
        stepper.start()
        stepper.join(timeout=0.5)
        assert stepper.is_alive() and len(moves) == n_moves, "a paused learner sent a move"
        resumed = _call(probe, resume, contract.RESUME.type.Request())
        assert resumed.success and "released" in resumed.message and "learner resumed" in resumed.message, \
            resumed.message
        wait_for(lambda: len(moves) > n_moves, 10, "the resumed learner's move")
        stepper.join(timeout=10)
        assert not env.paused and not env.latched
    finally:
        probe.close()
        env.close()
        out = stop(stack)
    assert "EMERGENCY STOP" in out


def _step_quietly(env: RosReacherEnv) -> None:
    try:
        env.step(np.zeros(3, np.float32))
    except Exception:  # noqa: BLE001 - no reward node here: the step times out after its move went out
        pass
