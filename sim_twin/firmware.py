"""What the uArm firmware does with each command, per dialect, against the twin's physics.

`receive_line` answers a request (or defers the answer), `realtime` executes a 4.x real-time character, `tick`
advances timed behaviour: V3 planner queue, V4 command queue with replies only when idle, deferred replies,
`@3` reports, `@6` tip-switch and `@9` events. 4.x suspend (`S1000 V0`, `!`, `@`) is grbl's feed hold: the move
pauses where it is and resumes (`S1000 V1`, `~`) towards the same target; `S1100` resets motion.
I/O and faults live in `serial_emulator`; wire formats in `serial_protocol`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from sim_twin.arm import UArmTwin
from sim_twin.serial_protocol import (
    Dialect,
    ProtocolError,
    Request,
    format_error,
    format_event,
    format_fields,
    format_ok,
    format_position_report,
    format_unknown_command,
    get_dialect,
    parse_request,
    parse_seq,
)
from uarm.kinematics import (
    UnreachableError,
    cartesian_to_polar,
    check_angles,
    check_reachable,
    forward_kinematics,
    min_radius_mm,
    polar_to_cartesian,
    segment_clears_base,
)

E_UNKNOWN, E_PARAMETER, E_UNREACHABLE, E_BUFFER_FULL, E_ROUTINE, E_MOTOR_DETACHED = 20, 21, 22, 23, 26, 27
V4_QUEUE_SIZE = 20
V4_MAX_SPEED = 200.0  # V4 F is treated as mm/s, clipped like the planner's feed limit
DEFAULT_SPEED_MM_PER_S = 100.0


@dataclass(frozen=True)
class Output:
    data: bytes
    is_reply: bool  # replies can be lost by the "missing reply" fault; events by "dropped lines" only


@dataclass
class _Result:
    kind: str  # "ok", "error", "unknown", "deferred"
    payload: str | None = None
    code: int = 0
    move: bool = False
    # For "deferred": the reply goes out once this returns True.
    ready: Callable[[float], bool] | None = None


_OK = _Result("ok")
_V3_ONLY = {"M2200", "G2203", "M2000"}
_V4_ONLY = {"S1000", "S1100", "M2121", "G2206"}
_ACCEPTED_SETTINGS = {
    "M2232",
    "M2233",
    "M2400",
    "M2410",
    "M2411",
    "M2412",
    "M2413",
    "M204",
    "M205",
    "M2210",
    "M2213",
    "M2240",
    "M2241",
}


class FirmwareEmulation:
    def __init__(self, twin: UArmTwin, dialect: str = "4.x") -> None:
        self.twin = twin
        self.powered = True
        self.dialect: Dialect = get_dialect(dialect)
        self._ready_at: float | None = None
        self._ready_lines_sent = True
        self.reset_state()

    # ------------------------------------------------------------------ board state
    def reset_state(self) -> None:
        """Power-on state; the arm keeps its pose (absolute encoders, no homing)."""
        self.twin.stop()
        self.twin.set_pump(False)
        self.motors_attached = [True, True, True, True]
        self.report_interval_s: float | None = None
        self._next_report = 0.0
        self.stop_events = False
        self.mode = 0
        self.wrist_deg = 90.0
        self.speed_mm_per_s = DEFAULT_SPEED_MM_PER_S
        self.v3_target_mm = self.twin.position_mm().copy()
        self._planner: deque[tuple[np.ndarray, float]] = deque()
        self._queue: deque[Request] = deque()
        self._held: deque[str] = deque()  # V3: lines waiting behind a blocking command
        self._pending: tuple[Request, _Result] | None = None
        self._was_moving = False
        self._last_tip = self.twin.tip_switch()
        self.suspended = False
        self._held_move: tuple[np.ndarray, float] | None = None  # the move a feed hold paused

    def boot(self, now: float, boot_delay_s: float) -> list[Output]:
        """Board reset: state cleared, banner; input is ignored until `accepting_input`."""
        self.reset_state()
        self._ready_at = now + boot_delay_s
        self._ready_lines_sent = False
        return [Output(format_event(self.dialect, line), False) for line in self.dialect.boot_lines]

    def accepting_input(self, now: float) -> bool:
        return self._ready_at is None or now >= self._ready_at

    # ------------------------------------------------------------------ requests
    def receive_line(self, line: str, now: float) -> list[Output]:
        if not self.accepting_input(now):
            return []  # the board flushes its receive buffer while booting
        if self.dialect.name == "3.x" and self._pending is not None:
            self._held.append(line)
            return []
        try:
            request = parse_request(line)
        except ProtocolError:
            return [Output(format_error(self.dialect, parse_seq(line), E_PARAMETER), True)]
        if request is None:
            return []
        if self.dialect.name == "4.x" and request.command[0] in "GM":
            if len(self._queue) >= V4_QUEUE_SIZE:
                return [Output(format_error(self.dialect, request.seq, E_BUFFER_FULL), True)]
            self._queue.append(request)
            return self._run_v4_queue(now)
        return self._answer(request, now)

    def _answer(self, request: Request, now: float) -> list[Output]:
        result = self._execute(request, now)
        if result.kind == "deferred":
            self._pending = (request, result)
            return []
        return [self._format(request, result)]

    def _format(self, request: Request, result: _Result) -> Output:
        d = self.dialect
        if result.kind == "unknown":
            if d.name == "3.x":
                return Output(format_unknown_command(d, request.text), True)
            return Output(format_error(d, request.seq, E_UNKNOWN), True)
        if result.kind == "error":
            return Output(format_error(d, request.seq, result.code, move=result.move), True)
        return Output(format_ok(d, request.seq, result.payload, move=result.move), True)

    def _run_v4_queue(self, now: float) -> list[Output]:
        out: list[Output] = []
        while self._pending is None and self._queue and not self.suspended:
            out.extend(self._answer(self._queue.popleft(), now))
        return out

    # ------------------------------------------------------------------ time
    def is_moving(self) -> bool:
        return self.twin.is_moving() or bool(self._planner)

    def tick(self, now: float) -> list[Output]:
        out: list[Output] = []
        if not self._ready_lines_sent and self._ready_at is not None and now >= self._ready_at:
            self._ready_lines_sent = True
            out.extend(Output(format_event(self.dialect, line), False) for line in self.dialect.ready_lines)
        if self._planner and not self.twin.is_moving():
            target, speed = self._planner[0]
            self.twin.begin_move(target, speed)
            self._planner.popleft()  # only now: is_moving() (read from other threads) never sees a gap
        released = self._pending is not None and not (self.dialect.name == "4.x" and self.suspended)
        if released and self._pending[1].ready is not None and self._pending[1].ready(now):
            request, result = self._pending
            self._pending = None
            out.append(self._format(request, _Result("ok", result.payload, move=result.move)))
            if self.dialect.name == "3.x":
                while self._held and self._pending is None:
                    out.extend(self.receive_line(self._held.popleft(), now))
        if self.dialect.name == "4.x":
            out.extend(self._run_v4_queue(now))
        moving = self.is_moving()
        if self._was_moving and not moving and self.stop_events:
            out.append(Output(format_event(self.dialect, "@9 V0"), False))
        self._was_moving = moving
        tip = self.twin.tip_switch()
        if tip != self._last_tip:
            out.append(Output(format_event(self.dialect, f"@6 N0 V{int(tip)}"), False))
            self._last_tip = tip
        if self.report_interval_s and now >= self._next_report:
            x, y, z = self.twin.position_mm()
            out.append(Output(format_position_report(self.dialect, x, y, z, self.wrist_deg), False))
            self._next_report = max(self._next_report + self.report_interval_s, now)
        return out

    # ------------------------------------------------------------------ command semantics
    def _execute(self, request: Request, now: float) -> _Result:
        code = request.command
        if (code in _V3_ONLY and self.dialect.name != "3.x") or (
            code in _V4_ONLY and self.dialect.name != "4.x"
        ):
            return _Result("unknown")
        if code in _ACCEPTED_SETTINGS:
            if code == "M2400":
                self.mode = int(request.get("S", 0) or 0)
            return _OK
        handler = self._handlers().get(code)
        if handler is None:
            return _Result("unknown")
        try:
            return handler(request, now)
        except _ParameterMissing:
            return _Result("error", code=E_PARAMETER)

    def _handlers(self) -> dict[str, Callable[[Request, float], _Result]]:
        return {
            "G0": self._move_absolute,
            "G1": self._move_absolute,
            "G2204": self._move_relative,
            "G2201": self._move_polar,
            "G2205": self._move_polar_relative,
            "G2202": self._move_joint,
            "G2004": self._dwell,
            "G2203": self._synchronize,
            "M2000": self._quick_stop,
            "S1000": self._suspend,
            "S1100": self._motion_reset,
            "M17": self._attach_all,
            "M2019": self._detach_all,
            "M2201": self._attach_one,
            "M2202": self._detach_one,
            "M2203": self._is_attached,
            "M2120": self._start_reports,
            "M2121": self._stop_reports,
            "M2122": self._stop_event_switch,
            "M2200": self._is_moving_query,
            "M2220": self._ik,
            "M2221": self._fk,
            "M2222": self._reachable,
            "M2231": self._pump,
            "P2200": lambda r, t: self._payload(
                B=self._angles()[0], L=self._angles()[1], R=self._angles()[2]
            ),
            "P2206": self._joint_angle,
            "P2220": self._position,
            "P2221": self._polar_position,
            "P2231": lambda r, t: _Result("ok", f"V{self.twin.pump_status()}"),
            "P2232": lambda r, t: _Result("ok", "V0"),
            "P2233": lambda r, t: _Result("ok", f"V{int(self.twin.tip_switch())}"),
            "P2234": lambda r, t: _Result("ok", f"V{int(self.powered)}"),
            "P2201": lambda r, t: _Result("ok", self.dialect.device_name_payload),
            "P2202": lambda r, t: _Result("ok", self.dialect.hardware_version),
            "P2203": lambda r, t: _Result("ok", self.dialect.firmware_version),
            "P2204": lambda r, t: _Result("ok", self.dialect.api_version),
            "P2205": lambda r, t: _Result("ok", "V0123456789AB"),
            "P2400": lambda r, t: _Result("ok", f"V{self.mode}"),
        }

    def _payload(self, **fields: float) -> _Result:
        return _Result("ok", format_fields(self.dialect, **fields))

    def _angles(self) -> np.ndarray:
        return self.twin.joint_angles_deg()

    def _last_target(self) -> np.ndarray:
        return self.v3_target_mm.copy() if self.dialect.name == "3.x" else self.twin.commanded_target_mm()

    def _speed(self, request: Request) -> float:
        feed = request.get("F")
        if feed is not None and feed > 0:
            # V3 feeds are Marlin mm/min; V4 takes the doc's 0..200 range as mm/s.
            self.speed_mm_per_s = feed / 60.0 if self.dialect.name == "3.x" else min(feed, V4_MAX_SPEED)
        return self.speed_mm_per_s

    def _move(self, target: np.ndarray, speed: float) -> _Result:
        unreachable = _Result("error", code=E_UNREACHABLE, move=True)
        if self.dialect.name == "4.x" and not all(self.motors_attached[:3]):
            return _Result("error", code=E_MOTOR_DETACHED)
        try:
            check_reachable(target, self.dialect.name, self.twin.config.geometry)
        except UnreachableError:
            return unreachable
        if self.dialect.name == "3.x":
            clearance = min_radius_mm(float(target[2]), "3.x")
            if not segment_clears_base(self.v3_target_mm, target, clearance):
                return _Result("error", code=E_ROUTINE, move=True)
            self.motors_attached = [True, True, True, True]  # Marlin enables the steppers for a move
            self.v3_target_mm = target.copy()
            self._planner.append((target, speed))
            return _Result("ok", move=True)  # "ok" on acceptance into the planner
        try:
            self.twin.begin_move(target, speed)
        except UnreachableError:
            return unreachable
        return _Result("deferred", ready=lambda at: not self.twin.is_moving())

    def _move_absolute(self, request: Request, now: float) -> _Result:
        target = self._last_target()
        for axis, letter in enumerate("XYZ"):
            value = request.get(letter)
            if value is not None:
                target[axis] = value
        return self._move(target, self._speed(request))

    def _move_relative(self, request: Request, now: float) -> _Result:
        if self.dialect.name == "4.x" and request.order[:4] != ("X", "Y", "Z", "F"):
            return _Result("error", code=E_PARAMETER)
        delta = np.array([request.get(axis, 0.0) or 0.0 for axis in "XYZ"])
        return self._move(self._last_target() + delta, self._speed(request))

    def _move_polar(self, request: Request, now: float) -> _Result:
        stretch, rotation, height = cartesian_to_polar(self._last_target())
        stretch = _value(request, "S", stretch)
        rotation = _value(request, "R", rotation)
        height = _value(request, "H", height)
        return self._move(polar_to_cartesian(stretch, rotation, height), self._speed(request))

    def _move_polar_relative(self, request: Request, now: float) -> _Result:
        stretch, rotation, height = cartesian_to_polar(self._last_target())
        target = polar_to_cartesian(
            stretch + _value(request, "S", 0.0),
            rotation + _value(request, "R", 0.0),
            height + _value(request, "H", 0.0),
        )
        return self._move(target, self._speed(request))

    def _move_joint(self, request: Request, now: float) -> _Result:
        joint = int(_required(request, "N"))
        angle = _required(request, "V")
        if joint == 3:
            self.wrist_deg = angle
            return _OK
        if joint not in (0, 1, 2):
            return _Result("error", code=E_PARAMETER)
        angles = self.twin.commanded_angles_deg()
        angles[joint] = angle
        try:
            check_angles(angles, self.dialect.name)
        except UnreachableError:
            return _Result("error", code=E_UNREACHABLE, move=True)
        result = self._move(forward_kinematics(angles, self.twin.config.geometry), self._speed(request))
        return _OK if result.kind == "ok" and self.dialect.name == "3.x" else result

    def _dwell(self, request: Request, now: float) -> _Result:
        seconds = _value(request, "P", 0.0) / 1000.0
        started: list[float] = []  # the dwell starts once queued motion has finished (Marlin synchronises)

        def ready(at: float) -> bool:
            if not started:
                if self.is_moving():
                    return False
                started.append(at)
            return at >= started[0] + seconds

        return _Result("deferred", ready=ready)

    def _synchronize(self, request: Request, now: float) -> _Result:
        return _Result("deferred", ready=lambda at: not self.is_moving())

    def _quick_stop(self, request: Request, now: float) -> _Result:
        self._planner.clear()
        self.twin.stop()
        self.v3_target_mm = self.twin.position_mm().copy()
        return _OK

    def _suspend(self, request: Request, now: float) -> _Result:
        if _value(request, "V", 0.0) == 0.0:
            self.hold()
        else:
            self.resume()
        return _OK

    def hold(self) -> None:
        """Feed hold: the running move pauses where it is; queued commands wait; no reply while held."""
        if not self.suspended and self.twin.is_moving():
            self._held_move = (self.twin.commanded_target_mm(), self.speed_mm_per_s)
        self.suspended = True
        self.twin.stop()

    def resume(self) -> None:
        """Cycle start: a paused move continues to its target; the queue runs again."""
        self.suspended = False
        if self._held_move is not None:
            target, speed = self._held_move
            self._held_move = None
            self.twin.begin_move(target, speed)

    def _motion_reset(self, request: Request, now: float) -> _Result:
        self._queue.clear()
        self.twin.stop()
        self.suspended = False
        self._held_move = None
        return _OK

    def power(self, on: bool) -> list[Output]:
        """External power changed (reference 1.2 `@5`): without it the steppers hold nothing; the board runs on."""
        self.powered = on
        if not on:
            self._planner.clear()
            self.twin.stop()
            self.twin.set_pump(False)
            self.motors_attached = [False, False, False, False]
        return [Output(format_event(self.dialect, f"@5 V{int(on)}"), False)]

    def realtime(self, char: bytes, now: float, boot_delay_s: float) -> list[Output]:
        """A 4.x real-time character, executed where it appears in the byte stream (reference 1.1):
        `?` status report (grbl 0.9j's format, inferred), `!` feed hold, `~` resume, `@` safety door (held
        like a feed hold), Ctrl-X soft reset (the board restarts: banner, state cleared)."""
        if char == b"?":
            state = "Hold" if self.suspended else "Run" if self.is_moving() else "Idle"
            x, y, z = self.twin.position_mm()
            pose = f"{x:.3f},{y:.3f},{z:.3f}"
            return [Output(format_event(self.dialect, f"<{state},MPos:{pose},WPos:{pose}>"), False)]
        if char in (b"!", b"@"):
            self.hold()
        elif char == b"~":
            self.resume()
        elif char == b"\x18":
            return self.boot(now, boot_delay_s)
        return []

    def _attach_all(self, request: Request, now: float) -> _Result:
        self.motors_attached = [True, True, True, True]
        return _OK

    def _detach_all(self, request: Request, now: float) -> _Result:
        self._planner.clear()
        self.twin.stop()
        self.motors_attached = [False, False, False, False]
        return _OK

    def _attach_one(self, request: Request, now: float) -> _Result:
        self.motors_attached[self._joint_index(request)] = True
        return _OK

    def _detach_one(self, request: Request, now: float) -> _Result:
        self.motors_attached[self._joint_index(request)] = False
        return _OK

    def _is_attached(self, request: Request, now: float) -> _Result:
        return _Result("ok", f"V{int(self.motors_attached[self._joint_index(request)])}")

    @staticmethod
    def _joint_index(request: Request) -> int:
        joint = int(_required(request, "N"))
        if joint not in (0, 1, 2, 3):
            raise _ParameterMissing("N")
        return joint

    def _start_reports(self, request: Request, now: float) -> _Result:
        interval = _required(request, "V")
        self.report_interval_s = interval if interval > 0 else None
        self._next_report = now
        return _OK

    def _stop_reports(self, request: Request, now: float) -> _Result:
        self.report_interval_s = None
        return _OK

    def _stop_event_switch(self, request: Request, now: float) -> _Result:
        self.stop_events = _required(request, "V") != 0.0
        return _OK

    def _is_moving_query(self, request: Request, now: float) -> _Result:
        return _Result("ok", f"V{int(self.is_moving())}")

    def _ik(self, request: Request, now: float) -> _Result:
        target = np.array([_required(request, axis) for axis in "XYZ"])
        try:
            b, lower, upper = check_reachable(target, self.dialect.name, self.twin.config.geometry)
        except UnreachableError:
            return _Result("error", code=E_UNREACHABLE)
        return self._payload(B=b, L=lower, R=upper)

    def _fk(self, request: Request, now: float) -> _Result:
        angles = np.array([_required(request, letter) for letter in "BLR"])
        x, y, z = forward_kinematics(angles, self.twin.config.geometry)
        return self._payload(X=x, Y=y, Z=z)

    def _reachable(self, request: Request, now: float) -> _Result:
        first, second, third = (_required(request, axis) for axis in "XYZ")
        # V3 reads the polar flag from S (a firmware quirk), V4 from P.
        polar = _value(request, "S" if self.dialect.name == "3.x" else "P", 0.0) == 1.0
        target = polar_to_cartesian(first, second, third) if polar else np.array([first, second, third])
        try:
            check_reachable(target, self.dialect.name, self.twin.config.geometry)
        except UnreachableError:
            return _Result("ok", "V0")
        return _Result("ok", "V1")

    def _pump(self, request: Request, now: float) -> _Result:
        self.twin.set_pump(_required(request, "V") != 0.0)
        return _OK

    def _joint_angle(self, request: Request, now: float) -> _Result:
        joint = self._joint_index(request)
        value = self.wrist_deg if joint == 3 else self._angles()[joint]
        return self._payload(V=value)

    def _position(self, request: Request, now: float) -> _Result:
        # V3 answers the last commanded target; V4 computes the pose from the encoders.
        x, y, z = self.v3_target_mm if self.dialect.name == "3.x" else self.twin.position_mm()
        return self._payload(X=x, Y=y, Z=z)

    def _polar_position(self, request: Request, now: float) -> _Result:
        source = self.v3_target_mm if self.dialect.name == "3.x" else self.twin.position_mm()
        s, r, h = cartesian_to_polar(source)
        return self._payload(S=s, R=r, H=h)


class _ParameterMissing(KeyError):
    pass


def _required(request: Request, letter: str) -> float:
    value = request.get(letter)
    if value is None or not math.isfinite(value):
        raise _ParameterMissing(letter)
    return value


def _value(request: Request, letter: str, default: float) -> float:
    value = request.get(letter)
    return default if value is None else value
