"""The arm's ROS face: topics and services of ``contract`` served for any ``ArmBackend``.

The execution (the command queue, generations, cancellation, the stop path with its race re-stop, the watchdog,
the stale checks) is ``uarm.arm_execution.ArmExecution``, a plain object; every command passes
``uarm.supervisor.ArmSupervisor`` before the backend sees it. This node converts messages and publishes what the
execution reports. Its own thread is the safety thread: a second rclpy node in this process with its own executor
serving STOP, ESTOP and RELEASE and publishing LATCH, so a pending pump call, a running move or a serial wait never
delays them.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import UInt8

from ros_nodes import contract
from ros_nodes.params import check_update, declare_settings, mm, motion_setting
from sslrl_core.settings import setting
from uarm.arm_execution import ArmExecution, LiveSettings, Outcome
from uarm.backend import ArmBackend
from uarm.motion_limits import MAX_STEP_M, SPEED_M_PER_S
from uarm.priority import raise_priority
from uarm.safety import load_safety_geometry
from uarm.supervisor import ArmSupervisor, SupervisorLimits

_MM = 1000.0
_LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN, "error": DiagnosticStatus.ERROR}

@dataclass(frozen=True)
class ArmNodeConfig:
    """The parameters of every arm node (the driver, the twin, the dry run): declared once here, with units and
    bounds; ``declare_settings`` makes the ROS parameters, their descriptions and their checks from it."""

    safety_file: str | None = setting(None, help="safety geometry file laid over config/ros/safety.yaml",
                                      unset="the site file, if any", flag=None)
    max_step_m: float = motion_setting(MAX_STEP_M, help="largest relative move per axis", flag=None)
    speed_m_per_s: float = motion_setting(SPEED_M_PER_S, flag=None)
    watchdog_timeout_s: float = setting(1.0, help="stop a relative move when no command came for this long",
                                        unit="s", low=0, low_open=True, flag=None)
    stale_move_s: float = setting(2.0, help="drop a relative move that waited longer than this in the queue",
                                  unit="s", low=0, low_open=True, flag=None)
    stale_goal_s: float = setting(20.0, help="drop an absolute goal that waited longer than this in the queue",
                                  unit="s", low=0, low_open=True, flag=None)
    pump_timeout_s: float = setting(10.0, help="a pump call not executed within this is cancelled (never executed "
                                    "later)", unit="s", low=0, low_open=True, flag=None)
    pump_max_on_s: float = setting(120.0, help="the pump is switched off after this long on (0: no limit)",
                                   unit="s", low=0, flag=None)
    pose_rate_hz: float = setting(10.0, help="pose publication rate while idle", unit="Hz", low=0, low_open=True,
                                  flag=None)


_FIXED = {"safety_file", "max_step_m", "watchdog_timeout_s", "stale_move_s", "stale_goal_s", "pump_max_on_s"}
_LIVE = {"speed_m_per_s", "pump_timeout_s", "pose_rate_hz"}  # changeable while the arm runs (ros2 param set)


def _kv(key: str, value: object) -> KeyValue:
    return KeyValue(key=key, value=str(value))


class _SafetyServer:
    """STOP, ESTOP and RELEASE on a node of their own with their own executor thread (ahead of everything)."""

    def __init__(self, arm: ArmNode) -> None:
        self.arm = arm
        # No global arguments: the launcher's `__node:=` remap and params file are for the arm node only.
        self.node = Node(f"{arm.get_name()}_safety", context=arm.context, use_global_arguments=False)
        self.latch_pub = self.node.create_publisher(contract.LATCH.type, contract.LATCH.name, contract.LATCH.qos_pub)
        self.node.create_service(contract.STOP.type, contract.STOP.name, self._on_stop)
        self.node.create_service(contract.ARM_ESTOP.type, contract.ARM_ESTOP.name, self._on_estop)
        self.node.create_service(contract.ARM_RELEASE.type, contract.ARM_RELEASE.name, self._on_release)
        self.node.create_timer(1.0, self.publish_latch)
        self.executor = SingleThreadedExecutor(context=arm.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=f"{arm.get_name()}-safety", daemon=True)

    def start(self) -> None:
        self.publish_latch()
        self._thread.start()

    def _spin(self) -> None:
        raise_priority(-10)
        while self.arm.context.ok() and not self.arm.execution.closing.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.1)
            except Exception as exc:  # noqa: BLE001 - keep serving stops whatever one callback did
                if not self.arm.context.ok():
                    return
                self.arm.get_logger().error(f"safety executor: {type(exc).__name__}: {exc}")

    def _on_stop(self, request, response):
        response.success, response.message = self.arm.execution.stop_now(
            latch=False, source=f"service {contract.STOP.name}", reason="stop requested")
        return response

    def _on_estop(self, request, response):
        response.success, response.message = self.arm.execution.stop_now(
            latch=True, source=f"service {contract.ARM_ESTOP.name}", reason="emergency stop requested")
        return response

    def _on_release(self, request, response):
        response.success, response.message = self.arm.execution.release(f"service {contract.ARM_RELEASE.name}")
        return response

    def publish_latch(self) -> None:
        latch = self.arm.supervisor.latch
        msg = DiagnosticStatus(level=DiagnosticStatus.ERROR if latch.engaged else DiagnosticStatus.OK,
                               name="uarm/latch", message=latch.describe(), hardware_id="uarm",
                               values=[_kv("engaged", str(latch.engaged).lower()), _kv("source", latch.source),
                                       _kv("reason", latch.reason), _kv("count", latch.count)])
        self.latch_pub.publish(msg)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self._thread.join(timeout=2.0)
        self.node.destroy_node()


class ArmNode(Node):
    """Serves MOVE, GOAL, POSE, COMMAND_RESULT, PUMP_STATUS, STATUS, LATCH, PUMP, STOP, ESTOP and RELEASE."""

    def __init__(self, backend_factory: Callable[[Node], ArmBackend], node_name: str = "uarm_driver",
                 **kwargs) -> None:
        super().__init__(node_name, **kwargs)
        self._declare_parameters()
        self.backend = backend_factory(self)  # may declare its own parameters (port, ...) on this node
        self.supervisor = ArmSupervisor(self.geometry, self.limits, reachable=self.backend.is_reachable)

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
        self.create_timer(1.0, self._publish_status)

        self.execution = ArmExecution(self.backend, self.supervisor, _Reporter(self), stale_goal_s=self.stale_goal_s,
                                      settings=self.live, name=self.get_name())
        self.safety = _SafetyServer(self)
        self.safety.start()  # stops are served from here on, even while the backend connects
        try:
            self.backend.connect()
        except BaseException:
            # The node is not returned: end its threads here, or the safety executor would still be spinning
            # when rclpy shuts down (a C++ abort, "terminate called without an active exception").
            self.execution.close_threads()
            self.safety.close()
            self.backend.close()
            raise
        self.execution.start()

    # --- parameters ----------------------------------------------------------------------------------
    def _declare_parameters(self) -> None:
        p, _ = declare_settings(self, ArmNodeConfig)  # a bad value: a one-line ValueError naming it
        self.geometry = load_safety_geometry(p["safety_file"])  # SafetyConfigError is a ValueError
        self.limits = SupervisorLimits(max_step_m=p["max_step_m"], watchdog_timeout_s=p["watchdog_timeout_s"],
                                       stale_move_s=p["stale_move_s"], pump_max_on_s=p["pump_max_on_s"])
        self.stale_goal_s = p["stale_goal_s"]
        self.live = LiveSettings(speed_mm_per_s=mm(p["speed_m_per_s"]), pump_timeout_s=float(p["pump_timeout_s"]),
                                 pose_rate_hz=float(p["pose_rate_hz"]))
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

    def _on_set_parameters(self, params) -> SetParametersResult:
        # Safety limits are fixed for the life of the node: restart it to change them. The others are checked
        # against their declaration as at start.
        for p in params:
            if p.name in _FIXED:
                return SetParametersResult(successful=False, reason=f"{p.name} is fixed while the arm runs")
        reason = check_update(self, ArmNodeConfig, params)
        return SetParametersResult(successful=not reason, reason=reason)

    def _on_parameters_set(self, params) -> None:
        """Take the settings that may change while the arm runs (``_LIVE``)."""
        for p in params:
            if p.name == "speed_m_per_s":
                self.live.speed_mm_per_s = mm(p.value)  # the backends (firmware) speak mm/s
            elif p.name == "pump_timeout_s":
                self.live.pump_timeout_s = float(p.value)
            elif p.name == "pose_rate_hz":
                self.live.pose_rate_hz = float(p.value)

    @property
    def speed_mm_per_s(self) -> float:
        return self.live.speed_mm_per_s

    @property
    def pump_timeout_s(self) -> float:
        return self.live.pump_timeout_s

    @property
    def pose_rate_hz(self) -> float:
        return self.live.pose_rate_hz

    # --- callbacks (executor thread): messages in ---------------------------------------------------
    def _on_move(self, msg) -> None:
        self.execution.submit("move", msg.vector, msg.header.stamp)

    def _on_goal(self, msg) -> None:
        self.execution.submit("goal", msg.point, msg.header.stamp)

    def _on_pump(self, request, response):
        response.success, response.message = self.execution.pump(bool(request.data))
        return response

    # --- publishing -----------------------------------------------------------------------------------
    def publish_pose(self, position_mm: np.ndarray):
        msg = PointStamped()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.header.frame_id = contract.BASE_FRAME
        msg.point.x, msg.point.y, msg.point.z = (float(c) / _MM for c in position_mm)
        self.pose_pub.publish(msg)
        return msg.header.stamp

    def publish_outcome(self, outcome: Outcome) -> None:
        """One COMMAND_RESULT per MOVE/GOAL; its ``reason`` is the machine-readable outcome
        (contract.COMMAND_REASONS)."""
        cmd = outcome.command
        status = DiagnosticStatus(level=_LEVELS[outcome.severity], name=f"uarm/{cmd.kind}", message=outcome.message,
                                  hardware_id="uarm")
        latch = self.supervisor.latch
        values = [_kv("command_stamp", contract.stamp_to_str(cmd.stamp)),
                  _kv("latch", "engaged" if latch.engaged else "released"), _kv("reason", outcome.reason)]
        if outcome.reached_mm is not None:
            values += [_kv("reached_stamp", contract.stamp_to_str(outcome.reached_stamp))]
            values += [_kv(axis, float(c) / _MM) for axis, c in zip("xyz", outcome.reached_mm, strict=True)]
        status.values = values
        self.result_pub.publish(status)

    def _publish_status(self) -> None:
        array_msg = DiagnosticArray()
        array_msg.header.stamp = self.get_clock().now().to_msg()
        health = dict(self.backend.health())
        supervisor = self.supervisor.status()
        level = DiagnosticStatus.OK if health.get("connected", "true") == "true" else DiagnosticStatus.ERROR
        if self.supervisor.engaged:
            level = DiagnosticStatus.ERROR
        last_error = self.execution.last_error
        values = {**health, **{k: str(v) for k, v in self.execution.faults.items()}, **supervisor,
                  "last_error": last_error or health.get("last_error", ""),
                  "watchdog_timeout_s": str(self.limits.watchdog_timeout_s)}  # the learner checks its cycle with it
        message = self.supervisor.latch.describe() if self.supervisor.engaged else (last_error or "ok")
        array_msg.status = [DiagnosticStatus(level=level, name="uarm/driver", message=message, hardware_id="uarm",
                                             values=[_kv(k, v) for k, v in values.items()])]
        self.status_pub.publish(array_msg)

    def after_command(self, command) -> None:
        """Worker thread: ``command`` (``uarm.arm_execution.ArmCommand``) has run; a subclass may act on it."""

    def shutdown(self) -> None:
        """Stop the threads, then the arm: its last acts are stop and pump off (the backend's close)."""
        try:
            self.execution.shutdown()
        finally:
            self.safety.close()


class _Reporter:
    """What the execution reports, published by the node (from the execution's threads)."""

    def __init__(self, node: ArmNode) -> None:
        self.node = node

    def pose(self, position_mm: np.ndarray):
        return self.node.publish_pose(position_mm)

    def pump_status(self, status: int) -> None:
        self.node.pump_pub.publish(UInt8(data=int(status)))

    def outcome(self, outcome: Outcome) -> None:
        self.node.publish_outcome(outcome)

    def latch_changed(self) -> None:
        self.node.safety.publish_latch()

    def executed(self, command) -> None:
        self.node.after_command(command)

    def warning(self, message: str) -> None:
        self.node.get_logger().warning(message)

    def error(self, message: str) -> None:
        self.node.get_logger().error(message)
