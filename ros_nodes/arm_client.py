"""The arm as routines see it over topics: ``move_to`` (GOAL, wait for its COMMAND_RESULT), pump, pose.

It offers the same methods as the twin API that ``uarm.reset_routine.pick_and_drop`` and
``calibration.routine`` call, so those routines run unchanged against the robot. The owning node must spin in
another thread (a MultiThreadedExecutor) because every call here blocks until a callback delivers the answer.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from geometry_msgs.msg import PointStamped
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from ros_nodes import contract
from ros_nodes.params import declare_settings
from ros_nodes.service_call import call_service
from ros_nodes.waiting import Mailbox
from sslrl_core.settings import setting
from uarm.kinematics import UnreachableError

_MM = 1000.0


class ArmStopped(RuntimeError):
    """The arm was stopped under the routine (a stop, an e-stop, the latch): the routine must abort, not skip a
    pose or retry. Not a ValueError, so routines that skip unreachable poses do not swallow it."""


@dataclass(frozen=True)
class SettleConfig:
    """The settle step of the routines that look after a move (calibration, reset)."""

    settle_s: float = setting(0.3, help="wait after each move before grabbing frames", unit="s", low=0, high=10,
                              flag=None)


def declare_settle(node: Node):
    """The ``settle_s`` parameter (``SettleConfig``) and the wait it names: a routine runs it once the move
    returned (the arm stopped), then takes only frames or detections stamped after it, and camera stamps are
    exposure times (the camera's latency subtracted), so what it sees was exposed after the arm had stopped and
    rung out."""
    seconds = float(declare_settings(node, SettleConfig)[0]["settle_s"])
    return lambda: time.sleep(seconds)


class RosArm:
    def __init__(self, node: Node, timeout_s: float = 30.0) -> None:
        self.node = node
        self.timeout_s = timeout_s
        group = ReentrantCallbackGroup()
        self._mail = Mailbox()
        self._results: dict[str, object] = {}
        self._pose: PointStamped | None = None
        self._pump_status: int | None = None
        self._target: PointStamped | None = None
        self._latch = None  # the driver's LATCH message (transient-local: the current state at once)
        self.goal_pub = node.create_publisher(contract.GOAL.type, contract.GOAL.name, contract.GOAL.qos_pub)
        node.create_subscription(contract.COMMAND_RESULT.type, contract.COMMAND_RESULT.name, self._on_result,
                                 contract.COMMAND_RESULT.qos_sub, callback_group=group)
        node.create_subscription(contract.POSE.type, contract.POSE.name, self._on_pose, contract.POSE.qos_sub,
                                 callback_group=group)
        node.create_subscription(contract.PUMP_STATUS.type, contract.PUMP_STATUS.name, self._on_pump_status,
                                 contract.PUMP_STATUS.qos_sub, callback_group=group)
        node.create_subscription(contract.TARGET.type, contract.TARGET.name, self._on_target,
                                 contract.TARGET.qos_sub, callback_group=group)
        self._refusals: list[tuple[int, str]] = []  # (frame stamp ns, reason) of the target node's "no target"s
        node.create_subscription(contract.TARGET_STATUS.type, contract.TARGET_STATUS.name, self._on_target_status,
                                 contract.TARGET_STATUS.qos_sub, callback_group=group)
        node.create_subscription(contract.LATCH.type, contract.LATCH.name, self._on_latch, contract.LATCH.qos_sub,
                                 callback_group=group)
        self.pump_client = node.create_client(contract.PUMP.type, contract.PUMP.name, callback_group=group)

    # --- callbacks ------------------------------------------------------------------------------------
    def _on_result(self, msg) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        self._mail.update(lambda: self._results.__setitem__(values.get("command_stamp", ""), msg))

    def _on_pose(self, msg) -> None:
        self._mail.update(lambda: setattr(self, "_pose", msg))

    def _on_pump_status(self, msg) -> None:
        self._mail.update(lambda: setattr(self, "_pump_status", int(msg.data)))

    def _on_target(self, msg) -> None:
        self._mail.update(lambda: setattr(self, "_target", msg))

    def _on_target_status(self, msg) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        if values.get("found") != "False":
            return
        try:
            stamp = contract.str_to_ns(values.get("stamp", ""))
        except ValueError:
            return

        def note() -> None:
            self._refusals.append((stamp, msg.message))
            del self._refusals[:-16]

        self._mail.update(note)

    def _on_latch(self, msg) -> None:
        self._mail.update(lambda: setattr(self, "_latch", msg))

    @property
    def latched(self) -> bool:
        return self._latch is not None and self._latch.level != self._latch.OK

    def check_not_latched(self) -> None:
        """Raise ArmStopped while the driver's stop latch is engaged."""
        latch = self._latch
        if latch is not None and latch.level != latch.OK:
            raise ArmStopped(latch.message)

    def wait_while_latched(self, timeout_s: float | None = None) -> None:
        """Block until the latch is released (None: forever, in slices)."""
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while self.latched:
            remaining = 0.5 if deadline is None else min(0.5, deadline - time.monotonic())
            if remaining <= 0:
                raise TimeoutError("the stop latch is still engaged")
            with self._mail.cond:
                self._mail.cond.wait(remaining)

    # --- the routine API (mm, robot frame) ------------------------------------------------------------
    def wait_until_ready(self, timeout_s: float = 20.0) -> None:
        if not self.pump_client.wait_for_service(timeout_sec=timeout_s):
            raise TimeoutError(f"the arm's {contract.PUMP.name} service did not appear in {timeout_s} s: "
                               "is the driver (or twin) node running?")
        self._mail.wait(lambda: self._pose, timeout_s, f"a pose on {contract.POSE.name}")

    def move_to(self, xyz_mm, speed_mm_per_s: float | None = None) -> None:
        """Absolute move; the driver's speed applies. Raises UnreachableError when the driver refuses it, and
        ArmStopped when a stop interrupted or dropped it or the latch refused it."""
        self.check_not_latched()
        msg = PointStamped()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = contract.BASE_FRAME
        msg.point.x, msg.point.y, msg.point.z = (float(c) / _MM for c in np.asarray(xyz_mm, float))
        key = contract.stamp_to_str(msg.header.stamp)
        self.goal_pub.publish(msg)
        result = self._mail.wait(lambda: self._results.pop(key, None), self.timeout_s, f"the result of goal {key}")
        if result.level != result.OK:
            values = {kv.key: kv.value for kv in result.values}
            if values.get("latch") == "engaged" or result.message.startswith(("interrupted", "dropped")):
                raise ArmStopped(f"arm move to {np.round(xyz_mm, 1).tolist()} mm stopped: {result.message}")
            if result.message.startswith("refused"):
                raise UnreachableError(result.message)
            raise RuntimeError(f"arm move to {np.round(xyz_mm, 1).tolist()} mm failed: {result.message}")

    def position_mm(self) -> np.ndarray:
        pose = self._mail.wait(lambda: self._pose, self.timeout_s, "a pose")
        return np.array([pose.point.x, pose.point.y, pose.point.z]) * _MM

    def set_pump(self, on: bool) -> None:
        if on:
            self.check_not_latched()
        response = call_service(self.pump_client, contract.PUMP.type.Request(data=bool(on)), self.timeout_s)
        if not response.success:
            if "EMERGENCY STOP" in response.message or response.message.startswith("dropped"):
                raise ArmStopped(f"pump {'on' if on else 'off'} refused: {response.message}")
            raise RuntimeError(f"pump {'on' if on else 'off'} failed: {response.message}")
        status = int(response.message.rsplit(" ", 1)[-1]) if response.message[-1:].isdigit() else None
        if status is not None:
            self._mail.update(lambda: setattr(self, "_pump_status", status))

    def pump_status(self) -> int:
        return self._mail.wait(lambda: self._pump_status, self.timeout_s, "the pump status")

    def run_for(self, seconds: float) -> None:
        time.sleep(seconds)  # the world runs on its own; waiting is all a client can do

    REFUSED_FRAMES = 3
    """Fresh frames in a row that the target node refused ("no target: ...") before the cube counts as not found."""

    def fresh_target_mm(self, timeout_s: float) -> np.ndarray | None:
        """The first target detection stamped after now; None once the target node refused ``REFUSED_FRAMES``
        fresh frames (its verdict: the cube is not there, or not sure), or when no verdict came within the
        timeout. Waiting for the verdict, not a fixed time: a loaded host that delivers frames late is waited
        for (up to ``timeout_s``), a desk without the cube is answered within a few frames."""
        since = contract.stamp_to_ns(self.node.get_clock().now().to_msg())

        def verdict():
            t = self._target
            if t is not None and contract.stamp_to_ns(t.header.stamp) > since:
                return t
            refused = [stamp for stamp, _ in self._refusals if stamp > since]
            return "refused" if len(refused) >= self.REFUSED_FRAMES else None

        try:
            target = self._mail.wait(verdict, timeout_s, "the target node's verdict on a fresh frame")
        except TimeoutError:
            return None
        if isinstance(target, str):
            return None
        return np.array([target.point.x, target.point.y, target.point.z]) * _MM
