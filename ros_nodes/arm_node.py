"""The arm's ROS face: topics and services of ``contract`` served for any ``ArmBackend``.

Every command is validated here before the backend sees it: NaN/inf and oversized relative moves are refused,
relative moves are clipped into the move box, absolute goals must lie in the workspace box, and the backend's
own reachability check runs last. One worker thread makes every backend call, so serial I/O never blocks the
executor; a watchdog stops the arm when moves stop arriving in the middle of a motion.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.node import Node
from std_msgs.msg import UInt8

from ros_nodes import contract
from uarm.backend import ArmBackend, ArmError, ArmRefused, MoveInterrupted

_MM = 1000.0


@dataclass
class _Command:
    kind: str  # move | goal | pump | stop-pump-query
    vector_m: np.ndarray | None
    stamp: object | None
    received: float
    done: threading.Event | None = None
    result: object = None


def _kv(key: str, value: object) -> KeyValue:
    return KeyValue(key=key, value=str(value))


class ArmNode(Node):
    """Serves MOVE, GOAL, POSE, COMMAND_RESULT, PUMP_STATUS, STATUS, PUMP and STOP for a backend."""

    def __init__(self, backend_factory: Callable[[Node], ArmBackend], node_name: str = "uarm_driver",
                 **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._declare_parameters()
        self.backend = backend_factory(self)  # may declare its own parameters (port, ...) on this node
        self._commanded_mm: np.ndarray | None = None
        self._queue: queue.Queue[_Command] = queue.Queue(maxsize=4)
        self._busy_with: _Command | None = None
        self._last_command_time = time.monotonic()
        self._stop_event = threading.Event()
        self._faults: dict[str, int] = {"refused": 0, "failed": 0, "watchdog_stops": 0, "dropped_stale": 0}
        self._last_error = ""

        self.pose_pub = self.create_publisher(contract.POSE.type, contract.POSE.name, contract.POSE.qos_pub)
        self.result_pub = self.create_publisher(contract.COMMAND_RESULT.type, contract.COMMAND_RESULT.name,
                                                contract.COMMAND_RESULT.qos_pub)
        self.pump_pub = self.create_publisher(contract.PUMP_STATUS.type, contract.PUMP_STATUS.name,
                                              contract.PUMP_STATUS.qos_pub)
        self.status_pub = self.create_publisher(contract.DRIVER_STATUS.type, contract.DRIVER_STATUS.name,
                                                contract.DRIVER_STATUS.qos_pub)
        self.create_subscription(contract.MOVE.type, contract.MOVE.name, self._on_move, contract.MOVE.qos_sub)
        self.create_subscription(contract.GOAL.type, contract.GOAL.name, self._on_goal, contract.GOAL.qos_sub)
        self.create_service(contract.PUMP.type, contract.PUMP.name, self._on_pump)
        self.create_service(contract.STOP.type, contract.STOP.name, self._on_stop)
        self.create_timer(0.05, self._watchdog)
        self.create_timer(1.0, self._publish_status)

        self.backend.connect()
        self._worker = threading.Thread(target=self._work, name=f"{node_name}-arm", daemon=True)
        self._worker.start()

    # --- parameters ----------------------------------------------------------------------------------
    def _declare_parameters(self) -> None:
        def declare(name, default, description):
            return self.declare_parameter(name, default, ParameterDescriptor(description=description)).value

        self.workspace_min = np.array(declare("workspace_min", [0.10, -0.20, 0.0], "goal box low corner, m"))
        self.workspace_max = np.array(declare("workspace_max", [0.32, 0.20, 0.20], "goal box high corner, m"))
        self.move_min = np.array(declare("move_min", [0.16, -0.11, 0.05], "box that relative moves are clipped "
                                         "into (the learner's action box), m"))
        self.move_max = np.array(declare("move_max", [0.28, 0.11, 0.17], "high corner of the move box, m"))
        self.max_step_m = declare("max_step_m", 0.015, "largest relative move per axis, m")
        self.speed_mm_per_s = declare("speed_mm_per_s", 150.0, "tool speed of moves, mm/s")
        self.watchdog_timeout_s = declare("watchdog_timeout_s", 1.0, "stop a relative move when no command came "
                                          "for this long")
        self.pose_rate_hz = declare("pose_rate_hz", 10.0, "pose publication rate while idle")
        self._check_parameters()
        self.add_on_set_parameters_callback(self._on_set_parameters)

    def _check_parameters(self) -> None:
        problems = []
        for low, high, name in ((self.workspace_min, self.workspace_max, "workspace"),
                                (self.move_min, self.move_max, "move box")):
            if low.shape != (3,) or high.shape != (3,) or np.any(low >= high) or not np.all(np.isfinite(low)):
                problems.append(f"{name} corners must be 3 finite numbers with min < max, got {low} / {high}")
        if np.any(self.move_min < self.workspace_min) or np.any(self.move_max > self.workspace_max):
            problems.append("the move box must lie inside the workspace box")
        if not 0 < self.max_step_m <= 0.05:
            problems.append(f"max_step_m must be in (0, 0.05] m, got {self.max_step_m}")
        if not 0 < self.speed_mm_per_s <= 300:
            problems.append(f"speed_mm_per_s must be in (0, 300], got {self.speed_mm_per_s}")
        if self.watchdog_timeout_s <= 0 or self.pose_rate_hz <= 0:
            problems.append("watchdog_timeout_s and pose_rate_hz must be > 0")
        if problems:
            raise ValueError(f"{self.get_name()}: invalid parameters: " + "; ".join(problems))

    def _on_set_parameters(self, params) -> SetParametersResult:
        # Safety limits are fixed for the life of the node: restart it to change them.
        for p in params:
            if p.name in ("workspace_min", "workspace_max", "move_min", "move_max", "max_step_m"):
                return SetParametersResult(successful=False, reason=f"{p.name} is fixed while the arm runs")
        return SetParametersResult(successful=True)

    # --- callbacks (executor thread): validate and queue ---------------------------------------------
    def _enqueue(self, cmd: _Command) -> None:
        self._last_command_time = time.monotonic()
        try:
            self._queue.put_nowait(cmd)
        except queue.Full:
            self._publish_result(cmd, ok=False, message="command queue full: at most 4 commands in flight")

    def _vector(self, msg, attr: str) -> np.ndarray:
        v = getattr(msg, attr)
        return np.array([v.x, v.y, v.z], dtype=float)

    def _on_move(self, msg) -> None:
        self._enqueue(_Command("move", self._vector(msg, "vector"), msg.header.stamp, time.monotonic()))

    def _on_goal(self, msg) -> None:
        self._enqueue(_Command("goal", self._vector(msg, "point"), msg.header.stamp, time.monotonic()))

    def _on_pump(self, request, response):
        cmd = _Command("pump", None, None, time.monotonic(), threading.Event(), bool(request.data))
        self._enqueue(cmd)
        if not cmd.done.wait(10.0):
            response.success, response.message = False, "pump command timed out"
        else:
            response.success, response.message = cmd.result
        return response

    def _on_stop(self, request, response):
        self.backend.stop()  # thread-safe by contract: interrupts the move in progress
        self._drain("stop requested")
        response.success, response.message = True, "arm stopped, queued commands dropped"
        return response

    def _drain(self, reason: str) -> None:
        while True:
            try:
                cmd = self._queue.get_nowait()
            except queue.Empty:
                return
            self._publish_result(cmd, ok=False, message=f"dropped: {reason}")
            if cmd.done is not None:
                cmd.result = (False, f"dropped: {reason}")
                cmd.done.set()

    def _watchdog(self) -> None:
        busy = self._busy_with
        if busy is not None and busy.kind == "move" and \
                time.monotonic() - self._last_command_time > self.watchdog_timeout_s:
            self.backend.stop()
            self._faults["watchdog_stops"] += 1
            self.get_logger().warning(f"watchdog: no command for {self.watchdog_timeout_s:.2f} s during a move; "
                                      "arm stopped")

    # --- worker thread: every backend call ----------------------------------------------------------
    def _work(self) -> None:
        period = 1.0 / self.pose_rate_hz
        while not self._stop_event.is_set():
            try:
                cmd = self._queue.get(timeout=period)
            except queue.Empty:
                self._publish_pose_safely()
                continue
            if time.monotonic() - cmd.received > max(self.watchdog_timeout_s, 2.0) and cmd.kind == "move":
                self._faults["dropped_stale"] += 1
                self._publish_result(cmd, ok=False, message="dropped: stale relative move")
                continue
            self._busy_with = cmd
            try:
                self._execute(cmd)
            finally:
                self._busy_with = None

    def _execute(self, cmd: _Command) -> None:
        try:
            if cmd.kind == "pump":
                self.backend.set_pump(cmd.result)
                status = self.backend.pump_status()
                self.pump_pub.publish(UInt8(data=int(status)))
                cmd.result = (True, f"pump {'on' if cmd.result else 'off'}, status {status}")
                return
            target = self._target_mm(cmd)
            reached = self.backend.move_to(target, self.speed_mm_per_s)
            self._commanded_mm = target
            stamp = self._publish_pose(reached)
            self._publish_result(cmd, ok=True, message="done", reached_mm=reached, reached_stamp=stamp)
        except MoveInterrupted as exc:  # stopped short (watchdog, STOP): report where the arm is now
            reached = exc.position_mm if exc.position_mm is not None else self.backend.position_mm()
            self._commanded_mm = np.asarray(reached, float)
            stamp = self._publish_pose(reached)
            self._publish_result(cmd, ok=True, message=f"stopped: {exc}", reached_mm=reached, reached_stamp=stamp)
        except ArmRefused as exc:
            self._faults["refused"] += 1
            self._publish_result(cmd, ok=False, message=f"refused: {exc}")
        except (ArmError, OSError) as exc:
            self._faults["failed"] += 1
            self._last_error = str(exc)
            self.get_logger().error(f"{cmd.kind} failed: {exc}")
            self._publish_result(cmd, ok=False, message=f"failed: {exc}")
            if cmd.kind == "pump":
                cmd.result = (False, f"failed: {exc}")
        finally:
            if cmd.done is not None:
                cmd.done.set()

    def _target_mm(self, cmd: _Command) -> np.ndarray:
        v = cmd.vector_m
        if not np.all(np.isfinite(v)):
            raise ArmRefused(f"non-finite {cmd.kind} {v.tolist()}")
        if cmd.kind == "move":
            if np.any(np.abs(v) > self.max_step_m * (1 + 1e-6)):
                raise ArmRefused(f"relative move {np.round(v, 4).tolist()} m exceeds max_step_m {self.max_step_m}")
            base = self._commanded_mm if self._commanded_mm is not None else self.backend.position_mm()
            target_m = np.clip(base / _MM + v, self.move_min, self.move_max)
        else:
            if np.any(v < self.workspace_min) or np.any(v > self.workspace_max):
                raise ArmRefused(f"goal {np.round(v, 4).tolist()} m is outside the workspace box "
                                 f"{self.workspace_min.tolist()}..{self.workspace_max.tolist()}")
            target_m = v
        target_mm = target_m * _MM
        if not self.backend.is_reachable(target_mm):
            raise ArmRefused(f"target {np.round(target_mm, 1).tolist()} mm is not reachable by the arm")
        return target_mm

    # --- publishing -----------------------------------------------------------------------------------
    def _publish_pose(self, position_mm: np.ndarray):
        msg = PointStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = contract.BASE_FRAME
        msg.point.x, msg.point.y, msg.point.z = (float(c) / _MM for c in position_mm)
        self.pose_pub.publish(msg)
        return msg.header.stamp

    def _publish_pose_safely(self) -> None:
        try:
            self._publish_pose(self.backend.position_mm())
            self.pump_pub.publish(UInt8(data=int(self.backend.pump_status())))
        except (ArmError, OSError) as exc:
            self._last_error = str(exc)

    def _publish_result(self, cmd: _Command, ok: bool, message: str, reached_mm=None, reached_stamp=None) -> None:
        if cmd.kind == "pump":
            return
        status = DiagnosticStatus(level=DiagnosticStatus.OK if ok else DiagnosticStatus.ERROR,
                                  name=f"uarm/{cmd.kind}", message=message, hardware_id="uarm")
        values = [_kv("command_stamp", contract.stamp_to_str(cmd.stamp))]
        if reached_mm is not None:
            values += [_kv("reached_stamp", contract.stamp_to_str(reached_stamp))]
            values += [_kv(axis, float(c) / _MM) for axis, c in zip("xyz", reached_mm, strict=True)]
        status.values = values
        self.result_pub.publish(status)

    def _publish_status(self) -> None:
        array_msg = DiagnosticArray()
        array_msg.header.stamp = self.get_clock().now().to_msg()
        health = dict(self.backend.health())
        level = DiagnosticStatus.OK if health.get("connected", "true") == "true" else DiagnosticStatus.ERROR
        values = [_kv(k, v) for k, v in {**health, **self._faults, "last_error": self._last_error}.items()]
        array_msg.status = [DiagnosticStatus(level=level, name="uarm/driver", message=self._last_error or "ok",
                                             hardware_id="uarm", values=values)]
        self.status_pub.publish(array_msg)

    def shutdown(self) -> None:
        """Stop the worker, then the arm: pump off and stopped (the backend's close)."""
        self._stop_event.set()
        self.backend.stop()
        self._worker.join(timeout=5.0)
        self.backend.close()

