"""The arm's ROS face: topics and services of ``contract`` served for any ``ArmBackend``.

Every command passes ``uarm.supervisor.ArmSupervisor`` (validation, clipping into the move box, workspace,
keep-out and joint-path checks, the stale drop, the watchdog decision, the pump-on limit, the stop latch)
before the backend sees it; this node only wires topics to it. Threads:

- the executor thread (``run_node``): MOVE/GOAL subscriptions and the PUMP service, which only queue work;
- one arm worker thread: every blocking backend call (moves, pump, pose polls);
- the safety thread: a second rclpy node in this process with its own executor serving STOP, ESTOP and
  RELEASE and publishing LATCH, so a pending pump call, a running move or a serial wait never delays them;
- the stopper thread: makes the backend's stop (and the e-stop's pump off) calls, so the services answer at
  once even when the arm's reply to the stop is lost;
- the watchdog thread: one stop per relative move that runs without fresh commands; the pump-on limit.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rcl_interfaces.msg import SetParametersResult
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import UInt8

from ros_nodes import contract
from ros_nodes.node_main import raise_priority
from ros_nodes.params import check_update, declare_settings, mm, motion_setting
from sslrl_core.settings import setting
from uarm.backend import ArmBackend, ArmError, ArmRefused, MoveInterrupted
from uarm.motion_limits import MAX_STEP_M, SPEED_M_PER_S
from uarm.safety import load_safety_geometry
from uarm.supervisor import ArmSupervisor, LatchedRefusal, SupervisorLimits

_MM = 1000.0
_QUEUE_SIZE = 4
_STOP_ANSWER_WAIT_S = 0.01  # a stop service waits this long for the arm's confirmation, then answers anyway
_WATCHDOG_PERIOD_S = 0.05
_RACE_WINDOW_S = 0.5  # a command dispatched this shortly before a stop may reach the arm after it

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


@dataclass
class _Command:
    kind: str  # move | goal | pump
    value: object  # the message's vector/point, or the pump's bool
    stamp: object | None
    received: float
    generation: int  # stops (and e-stops) since start when it was queued; an older command is dropped
    done: threading.Event = field(default_factory=threading.Event)
    result: tuple[bool, str] | None = None
    dispatched_at: float = 0.0  # monotonic time the worker took it
    _state: str = "queued"  # queued -> running | cancelled
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def claim(self) -> bool:
        """The worker takes the command; False if it was cancelled (its caller gave up): never run it then."""
        with self._lock:
            if self._state != "queued":
                return False
            self._state = "running"
            return True

    def cancel(self) -> bool:
        """The caller gives up; True if the command had not started (so it never will)."""
        with self._lock:
            if self._state == "queued":
                self._state = "cancelled"
                return True
            return self._state == "cancelled"

    def finish(self, ok: bool, message: str) -> None:
        self.result = (ok, message)
        self.done.set()


def _kv(key: str, value: object) -> KeyValue:
    return KeyValue(key=key, value=str(value))


class _Stopper:
    """The one thread that calls ``backend.stop()`` (and, for an e-stop, pump off). Requests coalesce: a stop
    asked while one is running is served by one more stop after it, never by a queue of them."""

    def __init__(self, node: ArmNode) -> None:
        self.node = node
        self._cond = threading.Condition()
        self._requested = 0
        self._completed = 0
        self._pump_off = False
        self._stop = False
        self._closing = False
        self.last_error = ""
        self._thread = threading.Thread(target=self._run, name=f"{node.get_name()}-stopper", daemon=True)
        self._thread.start()

    def request(self, stop: bool = True, pump_off: bool = False, wait_s: float = 0.0) -> bool:
        """Ask for a stop and/or pump off; wait up to ``wait_s`` for it; True if it completed in that time."""
        with self._cond:
            self._requested += 1
            ticket = self._requested
            self._stop |= stop
            self._pump_off |= pump_off
            self._cond.notify_all()
            return self._cond.wait_for(lambda: self._completed >= ticket, timeout=wait_s)

    def _run(self) -> None:
        raise_priority(-10)
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._requested > self._completed or self._closing)
                if self._closing:
                    return
                ticket, stop, pump_off = self._requested, self._stop, self._pump_off
                self._stop = self._pump_off = False
            if stop:
                self.node._stop_backend()
            if pump_off:
                self.node._pump_off_now()
            with self._cond:
                self._completed = ticket
                self._cond.notify_all()

    def close(self) -> None:
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self._thread.join(timeout=2.0)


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
        while self.arm.context.ok() and not self.arm._closing.is_set():
            try:
                self.executor.spin_once(timeout_sec=0.1)
            except Exception as exc:  # noqa: BLE001 - keep serving stops whatever one callback did
                if not self.arm.context.ok():
                    return
                self.arm.get_logger().error(f"safety executor: {type(exc).__name__}: {exc}")

    def _on_stop(self, request, response):
        response.success, response.message = self.arm.stop_now(latch=False, source=f"service {contract.STOP.name}",
                                                                reason="stop requested")
        return response

    def _on_estop(self, request, response):
        response.success, response.message = self.arm.stop_now(
            latch=True, source=f"service {contract.ARM_ESTOP.name}", reason="emergency stop requested")
        return response

    def _on_release(self, request, response):
        response.success, response.message = self.arm.release(f"service {contract.ARM_RELEASE.name}")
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
        self._commanded_m: np.ndarray | None = None
        self._position_m: np.ndarray | None = None  # last measured pose: where the next path starts
        self._queue: queue.Queue[_Command] = queue.Queue(maxsize=_QUEUE_SIZE)
        self._dispatch = threading.Lock()  # orders "the worker starts a command" against "a stop was asked"
        self._generation = 0
        self._stop_asked_at = 0.0
        self._busy_with: _Command | None = None
        self._closing = threading.Event()
        self._faults: dict[str, int] = {"failed": 0, "interrupted": 0, "stops": 0, "estops": 0}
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
        self.create_timer(1.0, self._publish_status)

        self._stopper = _Stopper(self)
        self.safety = _SafetyServer(self)
        self.safety.start()  # stops are served from here on, even while the backend connects
        try:
            self.backend.connect()
        except BaseException:
            # The node is not returned: end its threads here, or the safety executor would still be spinning
            # when rclpy shuts down (a C++ abort, "terminate called without an active exception").
            self._stopper.close()
            self.safety.close()
            self.backend.close()
            raise
        self._worker = threading.Thread(target=self._work, name=f"{node_name}-arm", daemon=True)
        self._worker.start()
        self._watchdog = threading.Thread(target=self._watch, name=f"{node_name}-watchdog", daemon=True)
        self._watchdog.start()

    # --- parameters ----------------------------------------------------------------------------------
    def _declare_parameters(self) -> None:
        p, _ = declare_settings(self, ArmNodeConfig)  # a bad value: a one-line ValueError naming it
        self.geometry = load_safety_geometry(p["safety_file"])  # SafetyConfigError is a ValueError
        self.limits = SupervisorLimits(max_step_m=p["max_step_m"], watchdog_timeout_s=p["watchdog_timeout_s"],
                                       stale_move_s=p["stale_move_s"], pump_max_on_s=p["pump_max_on_s"])
        self.stale_goal_s = p["stale_goal_s"]
        self._apply(p)
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)

    def _apply(self, p: dict) -> None:
        """Take the settings that may change while the arm runs (``_LIVE``) from ``p``."""
        if "speed_m_per_s" in p:
            self.speed_mm_per_s = mm(p["speed_m_per_s"])  # the backends (firmware) speak mm/s
        if "pump_timeout_s" in p:
            self.pump_timeout_s = float(p["pump_timeout_s"])
        if "pose_rate_hz" in p:
            self.pose_rate_hz = float(p["pose_rate_hz"])

    def _on_set_parameters(self, params) -> SetParametersResult:
        # Safety limits are fixed for the life of the node: restart it to change them. The others are checked
        # against their declaration as at start.
        for p in params:
            if p.name in _FIXED:
                return SetParametersResult(successful=False, reason=f"{p.name} is fixed while the arm runs")
        reason = check_update(self, ArmNodeConfig, params)
        return SetParametersResult(successful=not reason, reason=reason)

    def _on_parameters_set(self, params) -> None:
        self._apply({p.name: p.value for p in params if p.name in _LIVE})

    # --- the stop path (safety and watchdog threads) ---------------------------------------------------
    def stop_now(self, latch: bool, source: str, reason: str) -> tuple[bool, str]:
        """Stop the arm and drop every queued command; with ``latch``, also engage the latch and switch the
        pump off. Answers within ``_STOP_ANSWER_WAIT_S`` plus the time to queue the stop, whatever the arm does."""
        if latch:
            newly = self.supervisor.engage(source, reason)
            self._faults["estops"] += 1
            if newly:
                self.get_logger().warning(f"EMERGENCY STOP engaged by {source}: {reason}")
        else:
            self._faults["stops"] += 1
        with self._dispatch:
            self._generation += 1
            self._stop_asked_at = time.monotonic()
        dropped = self._drain(self.supervisor.latch.describe() if latch else f"stopped by {source}")
        confirmed = self._stopper.request(stop=True, pump_off=latch, wait_s=_STOP_ANSWER_WAIT_S)
        if latch:
            self.safety.publish_latch()
        what = "arm stopped" + (", pump off" if latch else "")
        if not confirmed:
            what = "stop sent to the arm" + (" (pump off next)" if latch else "") + \
                   ", confirmation pending (see /uarm/status)"
        tail = f"{dropped} queued command(s) dropped"
        if latch:
            tail += f"; {self.supervisor.latch.describe()}"
        return True, f"{what}; {tail}"

    def release(self, source: str) -> tuple[bool, str]:
        released = self.supervisor.release(source)
        self.safety.publish_latch()
        if released:
            self.get_logger().warning(f"stop latch released by {source}")
            return True, f"stop latch released by {source}: motion and pump are allowed again"
        return True, "the stop latch was not engaged"

    def _drain(self, reason: str) -> int:
        dropped = 0
        while True:
            try:
                cmd = self._queue.get_nowait()
            except queue.Empty:
                return dropped
            if cmd.claim():
                dropped += 1
                self._finish(cmd, False, f"dropped: {reason}", reason="stopped")

    def _stop_backend(self) -> None:
        """Stopper thread: stop the arm; a stop the arm did not confirm engages the latch (a fault)."""
        before = self.backend.health().get("stop_failures")
        gen = self._generation
        try:
            self.backend.stop()
        except Exception as exc:  # noqa: BLE001 - a stop must never kill the stopper
            self._last_error = f"stop failed: {exc}"
        after = self.backend.health().get("stop_failures")
        if before is not None and after != before:
            self._engage_fault(f"a stop was not confirmed by the arm ({self.backend.health().get('last_error')})")
        # A command the worker took just before the stop was asked may have reached the backend only after this
        # stop: give it a moment to end as interrupted, and stop once more if it is still running.
        asked = self._stop_asked_at
        deadline = time.monotonic() + 0.3

        def raced() -> bool:
            busy = self._busy_with
            return busy is not None and busy.kind != "pump" and busy.generation < gen and \
                busy.dispatched_at > asked - _RACE_WINDOW_S

        while raced() and time.monotonic() < deadline:
            time.sleep(0.01)
        if raced():
            self.backend.stop()

    def _pump_off_now(self) -> None:
        try:
            self.backend.set_pump(False)
            self.supervisor.note_pump(False)
        except (ArmError, OSError) as exc:
            self._last_error = f"pump off failed: {exc}"
            self.get_logger().error(self._last_error)

    def _engage_fault(self, reason: str) -> None:
        if self.supervisor.engage("watchdog", reason):
            self.get_logger().error(f"EMERGENCY STOP engaged by the watchdog: {reason}")
            with self._dispatch:
                self._generation += 1
            self._drain(self.supervisor.latch.describe())
            self._stopper.request(stop=False, pump_off=True)
            self.safety.publish_latch()

    def _watch(self) -> None:
        while not self._closing.wait(_WATCHDOG_PERIOD_S):
            busy = self._busy_with
            if self.supervisor.watchdog_should_stop(busy, busy.kind if busy else None):
                self.get_logger().warning(f"watchdog: no command for {self.limits.watchdog_timeout_s:.2f} s "
                                          "during a relative move; arm stopped")
                self._stopper.request(stop=True)
            if self.supervisor.pump_overdue():
                self.get_logger().warning(f"pump on longer than pump_max_on_s={self.limits.pump_max_on_s} s: "
                                          "switching it off")
                self._stopper.request(stop=False, pump_off=True)

    # --- callbacks (executor thread): queue ---------------------------------------------------------
    def _enqueue(self, cmd: _Command) -> bool:
        if cmd.kind != "pump":
            self.supervisor.note_command()
        try:
            self._queue.put_nowait(cmd)
            return True
        except queue.Full:
            cmd.claim()
            self._finish(cmd, False, f"refused: command queue full: at most {_QUEUE_SIZE} commands in flight",
                         reason="refused")
            return False

    def _on_move(self, msg) -> None:
        self._enqueue(_Command("move", msg.vector, msg.header.stamp, time.monotonic(), self._generation))

    def _on_goal(self, msg) -> None:
        self._enqueue(_Command("goal", msg.point, msg.header.stamp, time.monotonic(), self._generation))

    def _on_pump(self, request, response):
        on = bool(request.data)
        try:
            self.supervisor.check_pump(on)
        except ArmRefused as exc:
            response.success, response.message = False, f"refused: {exc}"
            return response
        cmd = _Command("pump", on, None, time.monotonic(), self._generation)
        if self._enqueue(cmd) and not cmd.done.wait(self.pump_timeout_s):
            if cmd.cancel():
                response.success = False
                response.message = (f"pump command timed out after {self.pump_timeout_s} s behind other arm "
                                    "commands and was cancelled: it will not be executed")
                return response
            cmd.done.wait(self.pump_timeout_s)  # already running: its own serial timeout ends it
        response.success, response.message = cmd.result or (False, "pump command did not finish")
        return response

    # --- worker thread: every backend call ----------------------------------------------------------
    def _work(self) -> None:
        while not self._closing.is_set():
            try:
                cmd = self._queue.get(timeout=1.0 / self.pose_rate_hz)  # read each time: it may be set live
            except queue.Empty:
                self._publish_pose_safely()
                continue
            with self._dispatch:
                if not cmd.claim():
                    continue  # cancelled by its caller (timed out) or dropped by a stop
                if cmd.generation != self._generation:
                    self._finish(cmd, False, "dropped: a stop came after it was sent", reason="stopped")
                    continue
                cmd.dispatched_at = time.monotonic()
                self._busy_with = cmd
            try:
                self._execute(cmd)
            finally:
                self._busy_with = None

    def _execute(self, cmd: _Command) -> None:
        try:
            if cmd.kind == "pump":
                self.supervisor.check_pump(cmd.value)  # the latch may have engaged while it waited
                self.backend.set_pump(cmd.value)
                if cmd.value and self.supervisor.engaged:  # latched between the check and the wire: undo it
                    self.backend.set_pump(False)
                    raise LatchedRefusal(f"pump on undone: {self.supervisor.latch.describe()}")
                self.supervisor.note_pump(cmd.value)
                status = self.backend.pump_status()
                self.pump_pub.publish(UInt8(data=int(status)))
                self._finish(cmd, True, f"pump {'on' if cmd.value else 'off'}, status {status}")
                return
            stale_after = self.limits.stale_move_s if cmd.kind == "move" else self.stale_goal_s
            if self.supervisor.is_stale(cmd.kind, cmd.received) or \
                    (cmd.kind == "goal" and time.monotonic() - cmd.received > stale_after):
                self._finish(cmd, False, f"dropped: stale {cmd.kind}: it waited more than {stale_after} s",
                             reason="stale")
                return
            position = self._position_m
            if position is None:
                position = np.asarray(self.backend.position_mm(), float) / _MM
            target_m = self.supervisor.plan(cmd.kind, cmd.value, position, self._commanded_m)
            reached = self.backend.move_to(target_m * _MM, self.speed_mm_per_s)
            self._commanded_m = target_m
            self._position_m = np.asarray(reached, float) / _MM
            stamp = self._publish_pose(reached)
            self._finish(cmd, True, "done", reached_mm=reached, reached_stamp=stamp)
        except MoveInterrupted as exc:  # stopped short (watchdog, STOP, ESTOP): never reported as done
            self._faults["interrupted"] += 1
            self._commanded_m = None
            reached = exc.position_mm
            if reached is None:
                try:
                    reached = self.backend.position_mm()
                except (ArmError, OSError):
                    reached = None
            stamp = self._publish_pose(reached) if reached is not None else None
            if reached is not None:
                self._position_m = np.asarray(reached, float) / _MM
            self._finish(cmd, False, f"interrupted: {exc}", reached_mm=reached, reached_stamp=stamp,
                         level=DiagnosticStatus.WARN, reason="interrupted")
        except ArmRefused as exc:  # the supervisor's refusals, the latch's included (with its state and reason)
            self._finish(cmd, False, f"refused: {exc}", reason="refused")
        except (ArmError, OSError) as exc:
            self._faults["failed"] += 1
            self._last_error = str(exc)
            self._position_m = None
            self._commanded_m = None
            self.get_logger().error(f"{cmd.kind} failed: {exc}")
            self._finish(cmd, False, f"failed: {exc}", reason=self._failure_reason())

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
            position = self.backend.position_mm()
            self._position_m = np.asarray(position, float) / _MM
            self._publish_pose(position)
            self.pump_pub.publish(UInt8(data=int(self.backend.pump_status())))
        except (ArmError, OSError) as exc:
            self._last_error = str(exc)

    def _failure_reason(self) -> str:
        """Why the backend failed, for the result's ``reason``: ``power`` when the arm reports no external power,
        else ``link`` (the port, the wire or the firmware did not answer as it should)."""
        try:
            power = self.backend.health().get("external_power", "unknown")
        except (ArmError, OSError):
            power = "unknown"
        return "power" if power == "off" else "link"

    def _finish(self, cmd: _Command, ok: bool, message: str, reached_mm=None, reached_stamp=None,
                level: int | None = None, reason: str = "done") -> None:
        """Answer a command: the pump's caller, or one COMMAND_RESULT per MOVE/GOAL. ``reason`` is the machine-
        readable outcome (contract.COMMAND_REASONS)."""
        if cmd.kind == "pump":
            cmd.finish(ok, message)
            return
        if level is None:
            level = DiagnosticStatus.OK if ok else DiagnosticStatus.ERROR
        status = DiagnosticStatus(level=level, name=f"uarm/{cmd.kind}", message=message, hardware_id="uarm")
        latch = self.supervisor.latch
        values = [_kv("command_stamp", contract.stamp_to_str(cmd.stamp)),
                  _kv("latch", "engaged" if latch.engaged else "released"), _kv("reason", reason)]
        if reached_mm is not None:
            values += [_kv("reached_stamp", contract.stamp_to_str(reached_stamp))]
            values += [_kv(axis, float(c) / _MM) for axis, c in zip("xyz", reached_mm, strict=True)]
        status.values = values
        self.result_pub.publish(status)
        cmd.finish(ok, message)

    def _publish_status(self) -> None:
        array_msg = DiagnosticArray()
        array_msg.header.stamp = self.get_clock().now().to_msg()
        health = dict(self.backend.health())
        supervisor = self.supervisor.status()
        level = DiagnosticStatus.OK if health.get("connected", "true") == "true" else DiagnosticStatus.ERROR
        if self.supervisor.engaged:
            level = DiagnosticStatus.ERROR
        values = {**health, **{k: str(v) for k, v in self._faults.items()}, **supervisor,
                  "last_error": self._last_error or health.get("last_error", "")}
        message = self.supervisor.latch.describe() if self.supervisor.engaged else (self._last_error or "ok")
        array_msg.status = [DiagnosticStatus(level=level, name="uarm/driver", message=message, hardware_id="uarm",
                                             values=[_kv(k, v) for k, v in values.items()])]
        self.status_pub.publish(array_msg)

    def shutdown(self) -> None:
        """Stop the threads, then the arm: its last acts are stop and pump off (the backend's close)."""
        self._closing.set()
        with self._dispatch:
            self._generation += 1
        self._drain("the driver is shutting down")
        try:
            self.backend.close()  # halt + pump off on the serial arm, pump off + stop on the twin
        finally:
            self._worker.join(timeout=5.0)
            self._stopper.close()
            self._watchdog.join(timeout=1.0)
            self.safety.close()
