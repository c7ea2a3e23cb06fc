"""The paper's automatic reset as a service: find the cube, pick it, drop it from height at a random spot in
the safe box, let it settle, re-detect it (bounded retries), go to the start pose. The routine is
``uarm.reset_routine.pick_and_drop``, the same code the twin env runs, driven over topics here. Before every
detection the arm moves out of the top camera's view and waits ``settle_s`` (the calibration's settle step), and
only detections in frames stamped after that count (camera stamps are exposure times).

One reset at a time, never one twice for a retry: a /reset call that arrives while a reset runs joins it (it is
answered with that reset's outcome; a third call at once is refused as busy), and the node publishes its state
and the latest reset's outcome on the latched ``/reset/outcome`` (contract.RESET_OUTCOME), which a learner whose
reply was lost in a link cut reads instead of waiting for its reset_timeout_s (``ros_nodes.reset_call``)."""

from __future__ import annotations

import sys
import threading
from dataclasses import dataclass, field

import numpy as np
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from ros_nodes import contract
from ros_nodes.arm_client import ArmStopped, RosArm, declare_settle
from ros_nodes.node_main import run_node
from ros_nodes.params import declare_settings, mm
from ros_nodes.service_call import ServiceUnavailable, call_service
from sslrl_core.settings import setting
from uarm.reset_routine import DropResetConfig, pick_and_drop
from uarm.safety import load_safety_geometry


@dataclass(frozen=True)
class ResetNodeConfig:
    """The reset node's parameters, with units and bounds (``declare_settings`` makes and checks them)."""

    detect_pose_m: list[float] = setting(
        default_factory=lambda: [0.11, -0.19, 0.15], length=3, unit="m", flag=None,
        help="where the arm waits, out of the top camera's view of the cube, while it is detected: x, y and z "
             "above the table")
    cube_size_m: float = setting(0.025, help="cube side", unit="m", low=0, low_open=True, flag=None)
    detect_timeout_s: float = setting(10.0, help="how long to wait for the target node's verdict on fresh frames "
                                                 "(a refused frame answers at once: 3 in a row are \"not found\"; "
                                                 "this bounds a host that delivers frames late)", unit="s", low=0,
                                      low_open=True, flag=None)
    max_attempts: int = setting(4, help="pick-and-drop attempts before the reset fails", unit="attempts", low=1,
                                flag=None)
    seed: int = setting(0, help="seed of the release points", flag=None)
    safety_file: str | None = setting(None, help="safety geometry file over config/ros/safety.yaml",
                                      unset="the site file, if any", flag=None)


@dataclass
class _Run:
    """One reset in progress: the callers that joined it wait on ``done`` for its reply."""

    number: int
    started: str
    done: threading.Event = field(default_factory=threading.Event)
    success: bool = False
    message: str = ""


class ResetNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("reset", **kwargs)

        p, _ = declare_settings(self, ResetNodeConfig)  # a bad value: a one-line ValueError naming it
        # The start pose and the table height are the safety geometry's (one definition for every node).
        geometry = load_safety_geometry(p["safety_file"])
        self.table_height_mm = geometry.table_z_m * 1000.0
        self.start_mm = geometry.home_m() * 1000.0
        self.detect_pose_mm = np.array(mm(p["detect_pose_m"]))
        self.cube_size_mm = mm(p["cube_size_m"])  # uarm.reset_routine works in mm
        self.detect_timeout_s = p["detect_timeout_s"]
        self.max_attempts = p["max_attempts"]
        seed = p["seed"]
        self.detect_pose_mm = self.detect_pose_mm + [0.0, 0.0, self.table_height_mm]  # z was above the table
        self.settle = declare_settle(self)  # the calibration's settle step, before every detection
        self.rng = np.random.default_rng(seed)
        self.config = DropResetConfig(max_attempts=int(self.max_attempts))
        self.arm = RosArm(self)
        group = ReentrantCallbackGroup()
        self.forget_client = self.create_client(contract.TARGET_FORGET.type, contract.TARGET_FORGET.name,
                                                callback_group=group)
        self.create_service(contract.RESET.type, contract.RESET.name, self._on_reset, callback_group=group)
        self.counts = {"calls": 0, "succeeded": 0, "failed": 0, "aborted": 0, "joined": 0, "busy": 0, "attempts": 0,
                       "retries": 0}
        """Every /reset call and its outcome; joined: calls answered with a reset already running; attempts are
        pick-and-drop attempts made, retries those after a failed attempt (logged with each reset)."""
        self._lock = threading.Lock()
        self._run: _Run | None = None  # the reset in progress
        self._last: _Run | None = None  # the latest finished reset
        self._joined = 0  # callers waiting on the reset in progress
        self._resets = 0  # resets started
        self.outcome_pub = self.create_publisher(contract.RESET_OUTCOME.type, contract.RESET_OUTCOME.name,
                                                 contract.RESET_OUTCOME.qos_pub)
        self.create_timer(1.0, self._publish_outcome, callback_group=group)
        self._publish_outcome()

    def _forget_target(self) -> None:
        try:  # the executor's other threads complete the call (the service group is reentrant)
            call_service(self.forget_client, contract.TARGET_FORGET.type.Request(), 5.0)
        except ServiceUnavailable:
            raise TimeoutError(f"{contract.TARGET_FORGET.name} is not available: is the target node running?") \
                from None

    def locate_cube(self) -> np.ndarray | None:
        """(The routine has moved the arm out of the way and let it settle.) Forget the old estimate and wait
        for a detection in a frame stamped after now."""
        self._forget_target()
        return self.arm.fresh_target_mm(self.detect_timeout_s)

    def _on_reset(self, request, response):
        with self._lock:
            self.counts["calls"] += 1
            run, mine = self._run, self._run is None
            if mine:
                self._resets += 1
                run = self._run = _Run(self._resets, contract.stamp_to_str(self.get_clock().now().to_msg()))
            elif self._joined >= 1:  # one caller waits on a running reset at most: the executor keeps its threads
                run = None
            else:
                self._joined += 1
        if run is None:
            response.success = False
            response.message = "reset refused: a reset is already running and a call waits on it; call again later"
            self._count("busy", response.message)
            return response
        if not mine:  # a retry (or a second caller) while a reset runs: answered with that reset's outcome
            run.done.wait()
            with self._lock:
                self._joined -= 1
            response.success, response.message = run.success, run.message
            self._count("joined", f"joined reset {run.number}: {run.message}")
            return response
        self._publish_outcome()
        try:
            return self._reset(response)
        finally:
            run.success, run.message = bool(response.success), response.message
            with self._lock:
                self._run, self._last = None, run
            run.done.set()
            self._publish_outcome()

    def _publish_outcome(self) -> None:
        with self._lock:
            run, last, calls = self._run, self._last, self.counts["calls"]
        latest = run or last
        msg = DiagnosticStatus(name="reset", hardware_id="reset")
        if last is None:
            msg.level, msg.message = DiagnosticStatus.OK, "no reset finished yet"
        else:
            msg.level = DiagnosticStatus.OK if last.success else DiagnosticStatus.ERROR
            msg.message = last.message
        values = {"state": "running" if run is not None else "idle", "reset": latest.number if latest else 0,
                  "started_stamp": latest.started if latest else "", "calls": calls,
                  "stamp": contract.stamp_to_str(self.get_clock().now().to_msg()),
                  "success": "" if last is None else str(last.success)}
        msg.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        self.outcome_pub.publish(msg)

    def _reset(self, response):
        try:
            self.arm.wait_until_ready(timeout_s=10.0)
            self.arm.check_not_latched()
            result = pick_and_drop(self.arm, self.locate_cube, self.rng, self.start_mm, self.table_height_mm,
                                   self.cube_size_mm, self.config, detect_pose_mm=self.detect_pose_mm,
                                   settle=self.settle)
        except ArmStopped as exc:  # the stop latch engaged mid-routine: abort, send nothing more
            response.success, response.message = False, f"reset aborted: {exc}"
            self._count("aborted", response.message)
            return response
        except (TimeoutError, RuntimeError, ValueError) as exc:
            response.success, response.message = False, f"reset failed: {exc}"
            self._count("failed", response.message)
            return response
        self.counts["attempts"] += result.attempts
        self.counts["retries"] += max(result.attempts - 1, 0)
        retried = f" (failed before: {'; '.join(result.failed_attempts)})" if result.failed_attempts else ""
        if result.success:
            cube = np.round(result.cube_mm, 1).tolist()
            response.success = True
            response.message = f"cube at {cube} mm after {result.attempts} attempt(s){retried}"
            self._count("succeeded", response.message)
        else:
            response.success = False
            response.message = f"reset failed after {result.attempts} attempt(s): {result.reason}{retried}"
            self._count("failed", response.message)
        return response

    def _count(self, outcome: str, message: str) -> None:
        with self._lock:
            self.counts[outcome] += 1
            totals = ", ".join(f"{k} {v}" for k, v in self.counts.items())
        line = f"{message} [resets: {totals}]"
        if outcome == "succeeded":
            self.get_logger().info(line)
        elif outcome == "joined":
            self.get_logger().warning(line)
        else:
            self.get_logger().error(line)


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(ResetNode, args, threads=4))  # the routine, a joined caller, callbacks


if __name__ == "__main__":
    main()
