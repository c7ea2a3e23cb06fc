"""The launcher's emergency stop: /estop halts the twin arm within one control period and pauses the learner."""

from __future__ import annotations

import threading
import time

import numpy as np
from geometry_msgs.msg import Vector3Stamped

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


def test_estop_halts_the_twin_arm_within_one_control_period_and_pauses_the_learner(tmp_path):
    stack = start("-m", "sslrl", "up", "twin", "--only", "twin", "--quiet", "--log-dir", str(tmp_path),
                  "--set", "twin.speed_mm_per_s=5.0", "--set", "twin.watchdog_timeout_s=10.0",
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
        estop = probe.node.create_client(contract.ESTOP.type, contract.ESTOP.name)
        pause = probe.node.create_client(contract.LEARNER_PAUSE.type, contract.LEARNER_PAUSE.name)
        wait_for(lambda: pub.get_subscription_count() > 0 and poses and frames and estop.service_is_ready()
                 and pause.service_is_ready(), 60, "the twin node, the launcher's /estop and the learner's pause")
        start_x = poses[-1][1]
        msg = Vector3Stamped()
        msg.header.stamp = probe.node.get_clock().now().to_msg()
        msg.vector.x = 0.015  # 15 mm at 5 mm/s: a 3 s move
        pub.publish(msg)
        # Idle poses come at 10 Hz; while a move runs none come: a 0.3 s gap means the arm is moving.
        wait_for(lambda: time.monotonic() - poses[-1][0] > 0.3, 5, "the move to start")
        t_stop = time.monotonic()
        reply = _call(probe, estop, contract.ESTOP.type.Request())
        assert reply.success, reply.message
        assert "learner paused" in reply.message
        t_result, result = wait_for(lambda: results[-1] if results else None, 5, "the stopped move's result")
        assert result.message.startswith("stopped"), result.message
        assert t_result - t_stop < CONTROL_PERIOD_S + TRANSPORT_S, f"stopped after {t_result - t_stop:.3f} s"
        stopped_x = float({kv.key: kv.value for kv in result.values}["x"])
        assert 0.0 < stopped_x - start_x < 0.012
        seen = len(poses)
        wait_for(lambda: len(poses) >= seen + 3, 5, "idle poses after the stop")
        assert np.allclose([x for _, x in poses[seen:]], stopped_x, atol=1e-4)  # a stopped arm stays put

        # The learner is paused: its step sends no move until resumed.
        assert env.paused
        n_moves = len(moves)
        stepper = threading.Thread(target=_step_quietly, args=(env,), daemon=True)
        stepper.start()
        stepper.join(timeout=0.5)
        assert stepper.is_alive() and len(moves) == n_moves, "a paused learner sent a move"
        assert _call(probe, pause, contract.LEARNER_PAUSE.type.Request(data=False)).success
        wait_for(lambda: len(moves) > n_moves, 5, "the resumed learner's move")
        stepper.join(timeout=10)
        assert not env.paused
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
