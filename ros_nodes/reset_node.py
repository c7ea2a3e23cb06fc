"""The paper's automatic reset as a service: find the cube, pick it, drop it from height at a random spot in
the safe box, let it settle, re-detect it (bounded retries), go to the start pose. The routine is
``uarm.reset_routine.pick_and_drop``, the same code the twin env runs, driven over topics here. Before every
detection the arm moves out of the top camera's view and waits ``settle_s`` (the calibration's settle step), and
only detections in frames stamped after that count (camera stamps are exposure times)."""

from __future__ import annotations

import sys
import threading
from dataclasses import dataclass

import numpy as np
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
        self.counts = {"calls": 0, "succeeded": 0, "failed": 0, "aborted": 0, "busy": 0, "attempts": 0, "retries": 0}
        self._running = threading.Lock()
        """Every /reset call and its outcome; attempts are pick-and-drop attempts made, retries those after a
        failed attempt (logged with each reset)."""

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
        self.counts["calls"] += 1
        # One routine drives the arm at a time: a caller whose earlier call timed out on its side must not start
        # a second reset while the first still moves the arm (the service group is reentrant).
        if not self._running.acquire(blocking=False):
            response.success = False
            response.message = "reset refused: a reset is already running; wait for it to finish and call again"
            self._count("busy", response.message)
            return response
        try:
            return self._reset(response)
        finally:
            self._running.release()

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
        self.counts[outcome] += 1
        totals = ", ".join(f"{k} {v}" for k, v in self.counts.items())
        line = f"{message} [resets: {totals}]"
        if outcome == "succeeded":
            self.get_logger().info(line)
        else:
            self.get_logger().error(line)


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(ResetNode, args, threads=3))


if __name__ == "__main__":
    main()
