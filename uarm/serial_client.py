"""`SerialArmBackend`: the uArm Swift Pro over its USB serial port (firmware 3.x and 4.x), as an `ArmBackend`.

One background reader thread per open port turns lines into replies (matched to requests by their `#n` id)
and events (`@1` ready, `@3` position reports, `@5` power, `@6` tip switch, `@9` stopped); callers block on
their own reply with a timeout. Public calls are serialised (the node drives them from one worker thread);
`stop()` and `health()` may be called from any thread at any time. Protocol facts and failure modes:
`shared/reference/uarm_and_real_robot_rl.md` sections 1 and 4.

Faults and what the caller sees:
- reply lost, or command lost before the board: the command is asked again every `retry_interval_s`, under a
  new id, until `command_timeout_s`; a reply to any of its ids answers it. Every command this backend sends
  is idempotent (absolute moves, setters, queries, stop), so asking again cannot double an action. Only when
  all are lost: `ArmError` (counted), the link stays up and the next call works;
- reply corrupted or cut short: rejected by the strict per-dialect parser of `uarm.wire` and asked again,
  never used. A digit changed on the wire passes every format check, so a position (and the firmware version,
  power and pump state) is used only when two independent sources agree (`pose_tolerance_mm`): two readings,
  or one reading and the target the arm reported reaching;
- moves: 3.x answers when the move is queued, then `M2200` is polled (a lost poll is asked again) until the
  arm says twice that it stopped; 4.x answers when the arm is idle, and when that reply is lost the encoders
  (`P2220`) are read; an arm that never started is sent the (absolute) move again. A move fails only when the
  arm is measured not to have arrived by its deadline, the move's own time plus `move_margin_s` counted from the
  send that the board accepted (3.x: its reply; 4.x: the last send, a move re-sent after a loss runs from then);
- duplicated or late replies and repeated ready lines: ignored (counted), they never satisfy a later request;
- board reset (banner, or a ready line without one mid-session): waiting calls fail with `ArmError`; the next
  call waits for the ready line and re-initialises (motors, suction mode, reports, pump state). `@5 V1` is a
  power event, and repeats the set-up only when power had been seen to go away; the first one after a boot
  (within `boot_timeout_s`) belongs to that boot even when it comes after the set-up, never a reset;
- connecting: set-up replies that are lost are asked again on the same port, and the board is probed when its
  ready line is lost. The port is opened without a DTR pulse where the platform allows (Windows: DTR/RTS low
  before open; POSIX: HUPCL cleared, so later re-opens keep DTR up) and re-opened only when it is gone;
- port vanished (`SerialException`/`OSError`): the call in progress, or else the next call, raises `ArmError`
  naming the fault once; the call after that re-opens the same path with bounded backoff.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
import serial

try:
    import termios
except ImportError:  # Windows
    termios = None

from uarm import wire
from uarm.backend import ArmError, ArmRefused, MoveInterrupted
from uarm.kinematics import (
    UnreachableError,
    check_reachable,
    forward_kinematics,
    min_radius_mm,
    segment_clears_base,
)
from uarm.port_holders import port_holders

T = TypeVar("T")

DIALECTS = ("3.x", "4.x")
SPEED_UNITS = ("auto", "mm/min", "mm/s")
_READ_POLL_S = 0.05  # reader wake-up period: how quickly it notices close()
_V3_IDLE_POLL_S = 0.05  # M2200 polling period on 3.x (an `@9 V0` event wakes the poll early)
_V4_POLL_S = 0.1  # P2220 polling period on 4.x while a move's reply is overdue
_READY_GRACE_S = 0.3  # wait this long for a ready line before probing the board with P2203
# Silent this long after an open, the board did not reset (or its banner was lost): probe it. Until then it may
# sit in its bootloader, which must not be sent bytes (an Arduino Mega's stk500v2 loader stays in it).
_BOOT_QUIET_S = 1.5
_GARBLE_LIMIT = 6  # corrupted replies to one command before giving up on the line
_AGREEMENT_READS = 6  # readings tried before concluding that no two agree
_MOVE_RESENDS = 2  # 4.x: times a move that never started is sent again
_MAX_BACKOFF_S = 2.0
_MAX_LINE_BYTES = 1024  # a "line" longer than any reply is noise without a terminator
_RECENT_IDS = 64
# The fastest tool speed each firmware is given: 3.x F10000 mm/min, the highest feed of the SDK's defaults and the
# official ROS node; 4.x F200, the top of the protocol PDF's "F = 0~200" (reference 1.0). Faster is clamped.
MAX_SPEED_MM_PER_S = {"3.x": 10000.0 / 60.0, "4.x": 200.0}
_REFUSAL_CODES = {"3.x": (22, 26), "4.x": (22,)}  # V3 E26 = path through the base ("routine unavailable")


@dataclass
class _Pending:
    """One command, sent under one or more ids (re-asks); the first parseable reply to any of them answers it."""

    command: str
    seqs: list[int] = field(default_factory=list)
    texts: deque[str] = field(default_factory=deque)
    arrived: threading.Event = field(default_factory=threading.Event)
    error: ArmError | None = None
    garbled: int = 0  # corrupted replies received for it


@dataclass
class SerialCounters:
    """What the line did to this client, counted since it was made; `health()` reports each by its name."""

    timeouts: int = 0  # commands that got no usable reply within command_timeout_s
    retries: int = 0  # commands asked again (unanswered past retry_interval_s)
    garbled_lines: int = 0  # corrupted replies or events rejected by the strict parser
    duplicate_lines: int = 0  # lines that arrived twice (a repeated ready line, report or banner)
    disagreeing_readings: int = 0  # readings that the next one contradicted (a changed digit)
    lost_moves_resent: int = 0  # 4.x moves the board never got, sent again
    moves_confirmed_by_polling: int = 0  # 4.x moves whose reply was lost, confirmed from the encoders
    junk_lines: int = 0  # lines that are no reply, event or banner (debug text, noise)
    duplicate_replies: int = 0  # replies to a request already answered
    late_replies: int = 0  # replies to a request that had given up
    board_resets: int = 0  # resets seen after the connect (banner, `@1`, a 3.x `@5 V1` without a banner)
    resets_on_open: int = 0  # resets caused by opening the port (DTR)
    power_restored: int = 0  # `@5 V1` after a power loss (motors re-attached)
    boot_power_reports: int = 0  # a boot's own `@5 V1` that came after its set-up began (not a reset)
    power_lost: int = 0  # `@5 V0` events
    link_faults: int = 0  # the port failed (vanished, read or write error)
    reconnects: int = 0  # the port re-opened after the first connect
    refusals: int = 0  # moves refused (host check or firmware)
    firmware_refusals: int = 0  # moves the firmware refused (E22, 3.x E26)
    speeds_clamped: int = 0  # moves sent at the firmware's fastest instead of the asked speed
    moves: int = 0  # move_to calls that reached the wire
    interrupted_moves: int = 0  # moves ended by stop()
    stops: int = 0  # stop() calls
    stop_failures: int = 0  # stops not delivered or not confirmed
    unknown_commands: int = 0  # 3.x `echo:Unknown command` lines
    report_fallbacks: int = 0  # 3.x poses read from joint angles because no `@3` report came
    reader_errors: int = 0  # bugs caught in the reader thread (the line was dropped, the reader kept running)


class _SetupRefused(ArmError):
    """Connecting cannot succeed by asking again (wrong dialect, no power, old firmware)."""


class _Link:
    """One open port and its reader thread."""

    def __init__(self, port: serial.Serial) -> None:
        self.serial = port
        self.reader: threading.Thread | None = None
        self.dead = threading.Event()
        self.closing = False
        self.reason = ""

    @property
    def alive(self) -> bool:
        return not self.dead.is_set()


class SerialArmBackend:
    """The uArm Swift Pro over pyserial. Millimetres and the firmware's robot frame (x forward, z up)."""

    def __init__(
        self,
        port: str,
        baudrate: int = 115200,
        *,
        dialect: str | None = None,
        command_timeout_s: float = 2.0,
        move_timeout_s: float = 15.0,
        boot_timeout_s: float = 5.0,
        retry_interval_s: float = 0.25,
        move_margin_s: float = 1.5,
        pose_tolerance_mm: float = 0.5,
        arrival_tolerance_mm: float = 1.0,
        reconnect_attempts: int = 5,
        reconnect_backoff_s: float = 0.25,
        speed_units: str = "auto",
        report_interval_s: float = 0.1,
        on_event: Callable[[str], None] | None = None,
    ) -> None:
        """`dialect`: "3.x" or "4.x" to insist on a firmware family (connect fails if `P2203` disagrees),
        None to detect it. `speed_units`: how `F` is written; "auto" uses mm/min on 3.x (Marlin feed) and
        mm/s on 4.x (the protocol PDF's 0..200). `report_interval_s`: period of `@3` reports (`M2120`),
        the measured pose on 3.x. `on_event`: called from the reader thread with every `@` line.
        `command_timeout_s`: how long one command may go unanswered in total; `retry_interval_s`: after how
        long an unanswered command is asked again. `move_timeout_s` caps every move; within it a move may
        take its own time (distance / speed) plus `move_margin_s`. `pose_tolerance_mm`: how close two
        position readings must be to confirm each other; `arrival_tolerance_mm`: how close to the target a
        confirmed pose must be for a move whose reply was lost to count as arrived."""
        if dialect not in (None, *DIALECTS):
            raise ValueError(f"dialect must be one of {DIALECTS} or None (detect), got {dialect!r}")
        if speed_units not in SPEED_UNITS:
            raise ValueError(f"speed_units must be one of {SPEED_UNITS}, got {speed_units!r}")
        for name, value in (
            ("command_timeout_s", command_timeout_s),
            ("move_timeout_s", move_timeout_s),
            ("boot_timeout_s", boot_timeout_s),
            ("report_interval_s", report_interval_s),
            ("retry_interval_s", retry_interval_s),
            ("move_margin_s", move_margin_s),
            ("pose_tolerance_mm", pose_tolerance_mm),
            ("arrival_tolerance_mm", arrival_tolerance_mm),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number, got {value}")
        if reconnect_attempts < 1 or reconnect_backoff_s < 0:
            raise ValueError("reconnect_attempts must be >= 1 and reconnect_backoff_s >= 0")
        self.port = str(port)
        self.baudrate = int(baudrate)
        self.command_timeout_s = float(command_timeout_s)
        self.move_timeout_s = float(move_timeout_s)
        self.boot_timeout_s = float(boot_timeout_s)
        self.retry_interval_s = float(retry_interval_s)
        self.move_margin_s = float(move_margin_s)
        self.pose_tolerance_mm = float(pose_tolerance_mm)
        self.arrival_tolerance_mm = float(arrival_tolerance_mm)
        self.reconnect_attempts = int(reconnect_attempts)
        self.reconnect_backoff_s = float(reconnect_backoff_s)
        self.speed_units = speed_units
        self.report_interval_s = float(report_interval_s)
        self.on_event = on_event
        self._configured_dialect = dialect

        self._lock = threading.Lock()  # state shared with the reader thread
        self._events = threading.Condition(self._lock)  # notified on `@3` and `@9`
        self._op_lock = threading.RLock()  # one public operation at a time (stop and health excepted)
        self._write_lock = threading.Lock()
        self._gate = threading.Lock()  # orders "write a move" against "stop() was called"
        self._closed = threading.Event()  # interrupts reconnect backoff on close()
        self._link: _Link | None = None
        self._pending: dict[int, _Pending] = {}
        self._seq = wire.SequenceCounter()
        self._answered: deque[int] = deque(maxlen=_RECENT_IDS)
        self._ready = threading.Event()
        self._booting = False
        self._banner_seen = False
        self._opened_at = 0.0
        self._boot_at = 0.0  # monotonic time the last boot began (open, banner, reset seen)
        self._boot_power_seen = True  # whether that boot's `@5 V1` came
        self._needs_init = True
        self._init_started = False
        self._wanted_open = False
        self._ever_connected = False
        self._fault_to_report: str | None = None
        self._dialect: str | None = dialect
        self._firmware = ""
        self._pump_wanted = False
        self._v3_commanded: np.ndarray | None = None  # what V3's P2220 answers: the last accepted target
        self._report: tuple[float, np.ndarray] | None = None  # (monotonic time, xyz) of the last `@3`
        self._report_text = ""
        self._last_pose: np.ndarray | None = None  # the last confirmed measured pose
        self._previous_line = ""
        self._stopped_at = 0.0  # monotonic time of the last `@9 V0`
        self._stop_generation = 0
        self._move_pending: _Pending | None = None  # the 4.x move waiting for its reply
        self._last_speed_mm_per_s = 100.0
        self._motion_unsettled = False  # a move ended abnormally and may still be running
        self._tip: bool | None = None
        self._power: bool | None = None
        self._last_error = ""
        self._recent_lines: deque[str] = deque(maxlen=8)
        self._counts = SerialCounters()

    # ================================================================== ArmBackend
    def connect(self) -> None:
        with self._op_lock:
            self._closed.clear()
            self._wanted_open = True
            link = self._link
            if link is not None and link.alive:
                if self._needs_init:
                    self._bring_up()
                return
            self._reconnect()

    def close(self) -> None:
        link = self._link
        if link is not None and link.alive and self._dialect is not None and not self._booting:
            # Stop first: on 4.x a queued M2231 would otherwise wait for the running move to end.
            with contextlib.suppress(Exception):
                self._halt()
            with contextlib.suppress(Exception):
                self._command("M2231 V0")
        self._pump_wanted = False
        self._wanted_open = False
        self._closed.set()
        self._shutdown_link(link, "port closed by close()")

    def is_reachable(self, xyz_mm: np.ndarray) -> bool:
        try:
            target = self._wire_target(xyz_mm)
        except ArmRefused:
            return False
        dialects = (self._dialect,) if self._dialect is not None else DIALECTS  # unknown yet: obey both
        for dialect in dialects:
            try:
                check_reachable(target, dialect)
            except UnreachableError:
                return False
        return True

    def move_to(self, xyz_mm: np.ndarray, speed_mm_per_s: float) -> np.ndarray:
        target = self._wire_target(xyz_mm)
        speed = float(speed_mm_per_s)
        if not (math.isfinite(speed) and speed > 0):
            raise ArmRefused(f"speed must be a positive number of mm/s, got {speed_mm_per_s!r}")
        with self._op_lock:
            self._ensure_ready()
            dialect = self._require_dialect()
            self._check_target(target, dialect)
            speed = self._clamped_speed(speed, dialect)
            self._last_speed_mm_per_s = speed
            if self._motion_unsettled:
                self._halt()  # never queue a move behind one that may still be running
            generation = self._stop_generation
            feed = speed * 60.0 if self._speed_unit(dialect) == "mm/min" else speed
            command = wire.build_command("G0", X=target[0], Y=target[1], Z=target[2], F=feed)
            try:
                return self._execute_move(target, command, dialect, generation)
            except ArmRefused:
                raise
            except MoveInterrupted:
                with self._lock:
                    self._counts.interrupted_moves += 1
                    self._v3_commanded = None
                raise
            except ArmError:
                with self._lock:
                    self._motion_unsettled = True
                with contextlib.suppress(ArmError):
                    self._halt()
                raise

    def position_mm(self) -> np.ndarray:
        with self._op_lock:
            self._ensure_ready()
            with self._lock:
                expect = None if self._last_pose is None or self._motion_unsettled else self._last_pose.copy()
            return self._confirmed_pose(after=time.monotonic() - 1.5 * self.report_interval_s, expect=expect)

    def set_pump(self, on: bool) -> None:
        with self._op_lock:
            self._ensure_ready()
            self._pump_wanted = bool(on)  # before sending: a reset in between re-applies it
            self._command(f"M2231 V{int(bool(on))}")

    def pump_status(self) -> int:
        with self._op_lock:
            self._ensure_ready()
            return self._query_agreed("P2231", lambda tokens: wire.parse_value(tokens, (0, 1, 2)))

    def stop(self) -> None:
        """Thread-safe; does not wait for the operation lock, so it reaches the arm while `move_to` blocks.

        Never raises (the node calls it from its watchdog, services and shutdown): a stop that could not be
        delivered is counted in `health()` as `stop_failures` with the reason in `last_error`, and the next
        `move_to` stops the arm before it sends anything."""
        with self._gate:
            self._stop_generation += 1
        with self._lock:
            self._counts.stops += 1
        try:
            self._deliver_stop()
        finally:
            with self._lock:  # the waiting move looks at the arm now, not at its deadline
                if self._move_pending is not None:
                    self._move_pending.arrived.set()
                self._events.notify_all()

    def _deliver_stop(self) -> None:
        link = self._link
        if link is None or not link.alive:
            if self._wanted_open:
                with self._lock:
                    self._counts.stop_failures += 1
                    self._last_error = (
                        f"{self.port}: stop not delivered, the serial link is down "
                        f"({link.reason if link else 'not open'}); re-opening the port resets the board, "
                        "which also stops it"
                    )
            return
        problem: ArmError | None = None
        for _ in range(2):  # stopping is idempotent and matters: one more try after a lost reply
            try:
                self._halt()
                return
            except ArmError as exc:
                problem = exc
                if not link.alive:
                    break
        with self._lock:
            self._counts.stop_failures += 1
            self._last_error = f"stop not confirmed: {problem}"

    def counters(self) -> SerialCounters:
        """A copy of the counters (``health()`` carries them too, as strings)."""
        with self._lock:
            return dataclasses.replace(self._counts)

    def health(self) -> dict[str, str]:
        with self._lock:
            link = self._link
            alive = link is not None and link.alive
            if not self._wanted_open:
                state = "closed"
            elif not alive:
                state = "disconnected"
            elif self._booting:
                state = "booting"
            elif self._needs_init:
                state = "initialising"
            else:
                state = "ready"
            report_age = "none" if self._report is None else f"{time.monotonic() - self._report[0]:.3f}"
            values = {
                "backend": "uarm-serial",
                "port": self.port,
                "connected": "true" if alive else "false",
                "state": state,
                "dialect": self._dialect or "unknown",
                "firmware": self._firmware or "unknown",
                "speed_units": self._speed_unit(self._dialect) if self._dialect else self.speed_units,
                "pump_wanted": "on" if self._pump_wanted else "off",
                "tip_switch": {None: "unknown", True: "pressed", False: "released"}[self._tip],
                "external_power": {None: "unknown", True: "on", False: "off"}[self._power],
                "last_report_age_s": report_age,
                "last_error": self._last_error,
            }
            values.update({name: str(count) for name, count in dataclasses.asdict(self._counts).items()})
        return values

    # ================================================================== moves
    def _execute_move(self, target: np.ndarray, command: str, dialect: str, generation: int) -> np.ndarray:
        started = time.monotonic()
        with self._lock:
            self._counts.moves += 1
            start = None if self._last_pose is None else self._last_pose.copy()
        if start is None:  # the move's own time, and whether it ever started, are measured from here
            start = self._confirmed_pose(after=started)
        speed = self._last_speed_mm_per_s
        own_time = float(np.linalg.norm(target - start)) / speed
        deadline = started + min(self.move_timeout_s, own_time + self.move_margin_s)
        try:
            if dialect == "3.x":
                pose = self._move_v3(target, command, generation, own_time, deadline)
            else:
                pose = self._move_v4(target, command, generation, start, own_time, started, deadline)
        except MoveInterrupted:
            raise
        except ArmError as exc:
            if self._stop_generation == generation:
                raise
            # stop() came first: the move is interrupted whatever went wrong while confirming where it stopped
            # (a lost reply, a dead link); it must never read as a failure that a retry could repeat.
            raise MoveInterrupted(f"{self.port}: move to {_mm(target)} interrupted by stop(); where the arm "
                                  f"stopped is not confirmed: {exc}", None) from exc
        if self._stop_generation != generation:
            raise MoveInterrupted(
                f"{self.port}: move to {_mm(target)} interrupted by stop(); the arm stopped at {_mm(pose)}", pose
            )
        return pose

    def _refused(self, reply: wire.Reply, target: np.ndarray, command: str, dialect: str) -> None:
        if reply.error_code in _REFUSAL_CODES[dialect]:
            with self._lock:
                self._counts.firmware_refusals += 1
                self._counts.refusals += 1
            raise ArmRefused(
                f"{self.port}: firmware {self._firmware} refused the move to {_mm(target)}: {reply.describe_error()};"
                " its reachability check disagrees with the host's at the workspace boundary, choose a target "
                "further inside"
            )
        self._raise_for_error(reply, command)

    def _move_v3(
        self, target: np.ndarray, command: str, generation: int, own_time: float, deadline: float
    ) -> np.ndarray:
        """3.x: `ok` means queued; then poll `M2200` until two answers in a row say stopped, and measure."""
        # Absolute: asking again cannot double it.
        reply = self._request(command, gate_generation=generation, validate=_no_payload)
        self._refused(reply, target, command, "3.x")
        with self._lock:
            self._v3_commanded = target.copy()
        # The reply says the move was queued: it runs from now at the latest, not from a first send that was lost.
        deadline = max(deadline, time.monotonic() + min(self.move_timeout_s, own_time + self.move_margin_s))
        stopped_answers = 0
        while time.monotonic() < deadline:
            interrupted = self._stop_generation != generation
            asked_at = time.monotonic()
            with self._lock:
                stopped_before = self._stopped_at
            try:
                moving = self._query("M2200", _parse_moving, timeout_s=max(0.05, deadline - asked_at))
            except ArmError:
                self._raise_if_link_lost()
                continue  # every re-ask of this poll was lost: poll again until the deadline
            stopped_answers = stopped_answers + 1 if not moving else 0
            if stopped_answers >= 2 or (interrupted and stopped_answers >= 1):
                # A changed digit can turn V1 into V0 once; the pose then settles the question.
                pose = self._confirmed_pose(after=asked_at, expect=None if interrupted else target)
                return pose
            with self._events:
                if self._stopped_at == stopped_before:
                    self._events.wait(timeout=_V3_IDLE_POLL_S)
        return self._arrived_or_fail(target, deadline)

    def _move_v4(
        self,
        target: np.ndarray,
        command: str,
        generation: int,
        start: np.ndarray,
        own_time: float,
        started: float,
        deadline: float,
    ) -> np.ndarray:
        """4.x: `ok` comes when the arm is idle again. When it is overdue, read the encoders: at the target is
        arrived (the reply was lost after the move ran); still at the start is a move the board never got,
        sent again; anywhere else the arm is moving or was stopped there."""
        pending = _Pending(command)
        with self._lock:
            self._move_pending = pending  # stop() wakes this wait
        try:
            self._transmit(pending, generation)
            deadline = max(deadline, time.monotonic() + min(self.move_timeout_s, own_time + self.move_margin_s))
            check_at = started + own_time + self.retry_interval_s
            previous: np.ndarray | None = None
            resends = 0
            while True:
                now = time.monotonic()
                if now >= deadline:
                    break
                if pending.arrived.wait(max(0.0, min(check_at, deadline) - now)):
                    reply = self._take(pending, _no_payload)
                    if reply is not None:
                        self._refused(reply, target, command, "4.x")
                        interrupted = self._stop_generation != generation
                        return self._confirmed_pose(after=time.monotonic(), expect=None if interrupted else target)
                    check_at = time.monotonic()  # a corrupted reply, or stop(): the pose tells, now
                    continue
                if time.monotonic() < check_at:
                    continue
                interrupted = self._stop_generation != generation
                poll_s = max(_V4_POLL_S, 4.0 * self.pose_tolerance_mm / self._last_speed_mm_per_s)
                check_at = time.monotonic() + poll_s
                try:
                    reading = self._read_pose_once(after=time.monotonic())
                except ArmError:
                    self._raise_if_link_lost()
                    continue
                if not interrupted and wire.poses_agree(reading, target, self.arrival_tolerance_mm):
                    with self._lock:
                        self._counts.moves_confirmed_by_polling += 1
                    return self._confirmed_pose(after=time.monotonic(), expect=target, first=reading)
                still = previous is not None and wire.poses_agree(reading, previous, self.pose_tolerance_mm)
                previous = reading
                if not still:
                    continue  # moving (or a corrupted reading): look again
                never_started = (
                    wire.poses_agree(reading, start, self.pose_tolerance_mm)
                    and not wire.poses_agree(start, target, 2.0 * self.pose_tolerance_mm)
                )
                if never_started and not interrupted and resends < _MOVE_RESENDS:
                    resends += 1
                    with self._lock:
                        self._counts.lost_moves_resent += 1
                    self._transmit(pending, generation)  # lost before the board: it never ran
                    sent_at = time.monotonic()
                    # The move runs from this send: its deadline does too (the lost send's time is not its own).
                    deadline = sent_at + min(self.move_timeout_s, own_time + self.move_margin_s)
                    check_at = sent_at + own_time + self.retry_interval_s
                    previous = None
                    continue
                if interrupted or not never_started:
                    # Still, neither at the start nor at the target: stopped (stop(), or blocked by contact)
                    # and its reply lost.
                    return self._confirmed_pose(after=time.monotonic(), first=reading)
        finally:
            with self._lock:
                self._move_pending = None
            self._finish(pending)
        return self._arrived_or_fail(target, deadline)

    def _arrived_or_fail(self, target: np.ndarray, deadline: float) -> np.ndarray:
        """The deadline passed without the firmware saying the move ended: measure where the arm is."""
        pose = self._confirmed_pose(after=time.monotonic(), expect=target)
        if wire.poses_agree(pose, target, self.arrival_tolerance_mm):
            return pose
        raise ArmError(
            f"{self.port}: the arm did not arrive at {_mm(target)} within the move's deadline "
            f"(its own time + move_margin_s={self.move_margin_s} s, at most move_timeout_s={self.move_timeout_s} s);"
            f" it was measured at {_mm(pose)} and is being stopped. Lower the distance or raise the speed"
        )

    def _raise_if_link_lost(self) -> None:
        """After a failed poll: a dead link or a board reset ends the move; a lost reply does not."""
        link = self._link
        with self._lock:
            reset = self._booting or self._needs_init
        if link is None or not link.alive:
            raise ArmError(f"{self.port}: serial link lost ({link.reason if link else 'not open'}) during a move")
        if reset:
            raise ArmError(f"{self.port}: the board reset during a move ({self._last_error})")

    # ================================================================== measured pose
    def _read_pose_once(self, after: float) -> np.ndarray:
        """One strictly parsed reading, not yet confirmed. 4.x P2220 reads the encoders; 3.x P2220 answers the
        commanded target, so 3.x takes the first `@3` report after `after`, or the joint angles (P2200)."""
        decimals = self._decimals()
        if self._require_dialect() == "4.x":
            return self._query("P2220", lambda tokens: wire.parse_xyz(tokens, decimals))
        wait_s = 3.0 * self.report_interval_s + _READ_POLL_S
        with self._events:
            fresh = self._events.wait_for(lambda: self._report is not None and self._report[0] > after, timeout=wait_s)
            if fresh:
                assert self._report is not None
                return self._report[1].copy()
            self._counts.report_fallbacks += 1
        return forward_kinematics(self._query("P2200", lambda tokens: wire.parse_angles(tokens, decimals)))

    def _confirmed_pose(
        self, after: float, expect: np.ndarray | None = None, first: np.ndarray | None = None
    ) -> np.ndarray:
        """A pose two independent sources agree on: a reading within `pose_tolerance_mm` of `expect` (the
        target the arm reported reaching, or the last confirmed pose), or of the reading before it."""
        previous = first
        for _ in range(_AGREEMENT_READS):
            reading = self._read_pose_once(after)
            if (expect is not None and wire.poses_agree(reading, expect, self.pose_tolerance_mm)) or (
                previous is not None and wire.poses_agree(reading, previous, self.pose_tolerance_mm)
            ):
                with self._lock:
                    self._last_pose = reading.copy()
                return reading
            if previous is not None:
                with self._lock:
                    self._counts.disagreeing_readings += 1
            previous = reading
            with self._lock:
                after = self._report[0] if self._report is not None else time.monotonic()
        raise ArmError(
            f"{self.port}: {_AGREEMENT_READS} position readings in a row disagree by more than "
            f"pose_tolerance_mm={self.pose_tolerance_mm} (the arm is moving, or the line corrupts them); "
            "none was used"
        )

    def _query_agreed(self, command: str, parse: Callable[[tuple[str, ...]], T]) -> T:
        """A value asked twice that came back the same twice: a changed digit passes the format check."""
        previous: list[T] = []
        for _ in range(_AGREEMENT_READS):
            value = self._query(command, parse)
            if previous and value == previous[-1]:
                return value
            if previous:
                with self._lock:
                    self._counts.disagreeing_readings += 1
            previous.append(value)
        raise ArmError(f"{self.port}: {_AGREEMENT_READS} answers to '{command}' in a row disagree: {previous}")

    def _decimals(self) -> int:
        return wire.DECIMALS[self._require_dialect()]

    def _halt(self) -> None:
        """Stop motion and drop queued moves: 3.x `M2000`; 4.x suspend (`S1000 V0`) then motion reset
        (`S1100`, which clears the queue and resumes accepting moves). `!` is avoided (reference 1.1)."""
        with self._lock:
            booting, dialect = self._booting, self._dialect
        if booting or dialect is None:
            return  # a board that is resetting is not moving, and would ignore the command
        problem: ArmError | None = None
        for command in ("M2000",) if dialect == "3.x" else ("S1000 V0", "S1100"):
            try:
                self._command(command)
            except ArmError as exc:  # still send S1100: a suspended 4.x queue would block every later move
                problem = problem or exc
        with self._lock:
            self._v3_commanded = None  # M2000 re-targets to wherever the arm stopped
            self._motion_unsettled = problem is not None
        if problem is not None:
            raise problem

    def _check_target(self, target: np.ndarray, dialect: str) -> None:
        """Raise ArmRefused unless the firmware's own rules accept the target (checked before sending)."""
        try:
            check_reachable(target, dialect)
        except UnreachableError as exc:
            with self._lock:
                self._counts.refusals += 1
            raise ArmRefused(f"{self.port}: not sent: {exc}") from exc
        if dialect != "3.x":
            return
        # 3.x also refuses (E26) a straight path that passes too close to the base axis.
        start = self._v3_commanded
        if start is None:
            decimals = self._decimals()
            start = self._query_agreed("P2220", lambda tokens: tuple(wire.parse_xyz(tokens, decimals)))
            start = np.array(start)
            with self._lock:
                self._v3_commanded = start
        clearance = min_radius_mm(float(target[2]), dialect)
        if not segment_clears_base(start, target, clearance):
            with self._lock:
                self._counts.refusals += 1
            raise ArmRefused(
                f"{self.port}: not sent: the path from {_mm(start)} to {_mm(target)} passes within "
                f"{clearance:.1f} mm of the base axis, which firmware 3.x refuses (E26); go via a waypoint"
            )

    def _wire_target(self, xyz_mm: np.ndarray) -> np.ndarray:
        """The target exactly as the firmware will parse it (so the check covers what is sent)."""
        try:
            xyz = np.asarray(xyz_mm, dtype=float)
        except (TypeError, ValueError):
            raise ArmRefused(f"target {xyz_mm!r} is not an (x, y, z) triple in mm") from None
        if xyz.shape != (3,) or not np.all(np.isfinite(xyz)):
            raise ArmRefused(f"target {xyz_mm!r} is not a finite (x, y, z) triple in mm")
        return np.array([wire.wire_value(v) for v in xyz])

    def _clamped_speed(self, speed: float, dialect: str) -> float:
        """`speed` within the firmware's fastest; a faster one is clamped, counted and said in `last_error`."""
        fastest = MAX_SPEED_MM_PER_S[dialect]
        if speed <= fastest:
            return speed
        with self._lock:
            self._counts.speeds_clamped += 1
            self._last_error = (
                f"speed {speed:g} mm/s is above firmware {dialect}'s fastest ({fastest:.1f} mm/s): moved at "
                f"{fastest:.1f} mm/s"
            )
        return fastest

    def _speed_unit(self, dialect: str | None) -> str:
        if self.speed_units != "auto":
            return self.speed_units
        return "mm/min" if dialect == "3.x" else "mm/s"

    def _require_dialect(self) -> str:
        if self._dialect is None:
            raise ArmError(f"{self.port}: firmware dialect unknown; connect() has not completed")
        return self._dialect

    # ================================================================== connection lifecycle
    def _ensure_ready(self) -> None:
        if not self._wanted_open:
            raise ArmError(f"{self.port}: not connected; call connect() first")
        link = self._link
        if link is None or not link.alive:
            with self._lock:
                fault, self._fault_to_report = self._fault_to_report, None
            if fault is not None:
                raise ArmError(fault)  # tell the caller once; the next call re-opens the port
            self._reconnect()
            return
        if self._needs_init:
            self._bring_up()

    def _reconnect(self) -> None:
        """Open the port (if it is not open) and bring the board up. A set-up that fails on a live port is
        tried again on the same port: re-opening would reset the board and lose nothing but time."""
        delay = self.reconnect_backoff_s
        last: ArmError | None = None
        for attempt in range(1, self.reconnect_attempts + 1):
            try:
                link = self._link
                if link is None or not link.alive:
                    self._open()
                self._bring_up()
            except _SetupRefused:
                self._shutdown_link(self._link, "connect refused")
                raise
            except ArmError as exc:
                last = exc
                if attempt == self.reconnect_attempts or self._closed.wait(delay):
                    break
                delay = min(max(2.0 * delay, 0.05), _MAX_BACKOFF_S)
                continue
            with self._lock:
                if self._ever_connected:
                    self._counts.reconnects += 1
                self._ever_connected = True
            return
        self._shutdown_link(self._link, f"connect failed after {attempt} attempt(s)")
        raise ArmError(f"{self.port}: could not connect to the arm after {attempt} attempt(s): {last}") from last

    def _open(self) -> None:
        self._shutdown_link(self._link, "re-opening")
        with self._lock:
            self._booting = True  # until a ready line or an answer: the open may have reset the board
            self._banner_seen = False
            self._opened_at = time.monotonic()
            self._boot_started_locked()  # the open may reset the board
            self._needs_init = True
            self._init_started = False
            self._ready.clear()
            self._report = None
            self._last_pose = None
            self._v3_commanded = None
            self._motion_unsettled = False
            self._recent_lines.clear()
            self._previous_line = ""
            if self._configured_dialect is None:
                self._dialect = None  # re-detected: the board on this path may have been re-flashed
        port = serial.Serial()
        port.port, port.baudrate, port.timeout, port.exclusive = self.port, self.baudrate, _READ_POLL_S, True
        if os.name == "nt":
            port.dtr = port.rts = False  # Windows opens with the lines as set: no auto-reset pulse at all
        try:
            port.open()
        except (serial.SerialException, OSError, ValueError) as exc:
            if "exclusively lock" in str(exc):  # pyserial's flock: another program has the port open
                holders = port_holders(self.port)
                raise _SetupRefused(
                    f"{self.port}: the serial port is held by another program: "
                    f"{', '.join(holders) if holders else f'not visible to this user (try: fuser -v {self.port})'};"
                    " stop it (uArm Studio, a terminal, another driver node) and start again"
                ) from exc
            raise ArmError(
                f"{self.port}: cannot open the serial port ({exc}). Check that the arm is plugged in and "
                f"switched on, that the path exists (ls -l {self.port}), that you may open it (dialout group), "
                "and that no other program (uArm Studio, another node) holds it"
            ) from exc
        _keep_dtr_up_on_close(port)
        link = _Link(port)
        self._link = link
        link.reader = threading.Thread(target=self._read_loop, args=(link,), name="uarm-serial-reader", daemon=True)
        link.reader.start()

    def _bring_up(self) -> None:
        """Wait for the ready line of a (re)booting board, then initialise it."""
        self._await_ready()
        self._initialise()

    def _await_ready(self) -> None:
        """The board is ready when its ready line comes or it answers P2203. The ready line may be lost, and a
        board that did not reset on this open prints none: probe it, once its firmware runs (a banner line came)
        or after `_BOOT_QUIET_S` of silence."""
        deadline = time.monotonic() + self.boot_timeout_s
        problem = ArmError("not asked: the board was silent since the open and may still be in its bootloader")
        while not self._ready.wait(max(0.0, min(_READY_GRACE_S, deadline - time.monotonic()))):
            with self._lock:
                firmware_running = self._banner_seen or time.monotonic() - self._opened_at >= _BOOT_QUIET_S
            if time.monotonic() >= deadline:
                with self._lock:
                    seen = list(self._recent_lines)
                raise ArmError(
                    f"{self.port}: no ready line ('@1' from firmware 4.x, '@5 V1' from 3.x) within "
                    f"boot_timeout_s={self.boot_timeout_s} s of the board's reset, and no answer to P2203 "
                    f"({problem}). Lines received: {seen or 'none'}. Check the arm's power switch and 12 V supply, "
                    f"the baud rate ({self.baudrate}), that the port is the arm's, and raise boot_timeout_s for "
                    "a slow boot"
                )
            if not firmware_running:
                continue
            if self._probe(min(self.retry_interval_s, deadline - time.monotonic())):
                with self._lock:
                    self._booting = False
                    self._ready.set()
            else:
                problem = ArmError("the probe went unanswered")

    def _probe(self, budget_s: float) -> bool:
        """Ask P2203 once; True if any reply came (even a corrupted one: the board is up). Ends early when the
        ready line arrives meanwhile. A probe of a booting board is expected to go unanswered: not a timeout."""
        pending = _Pending("P2203")
        deadline = time.monotonic() + max(0.05, budget_s)
        try:
            self._transmit(pending, while_booting=True)
            while time.monotonic() < deadline and not self._ready.is_set():
                if pending.arrived.wait(min(_READ_POLL_S, max(0.0, deadline - time.monotonic()))):
                    with self._lock:
                        if pending.error is not None:
                            raise pending.error
                    return True
        finally:
            self._finish(pending)
        return self._ready.is_set()

    def _initialise(self) -> None:
        """Set the board up; every step is asked again on this port when its reply is lost."""
        with self._lock:
            self._init_started = True
        version = self._query_agreed("P2203", wire.parse_version)
        try:
            detected = wire.dialect_of_version(version)
        except ValueError as exc:
            raise _SetupRefused(f"{self.port}: {exc}") from exc
        firmware = "V" + ".".join(map(str, version))
        if self._configured_dialect is not None and detected != self._configured_dialect:
            raise _SetupRefused(
                f"{self.port}: the arm runs firmware {firmware} (dialect {detected}) but dialect="
                f"{self._configured_dialect!r} was configured; set dialect=None to detect it, or flash the firmware"
            )
        with self._lock:
            self._dialect, self._firmware = detected, firmware
        powered = self._query_agreed("P2234", lambda tokens: wire.parse_value(tokens, (0, 1))) == 1
        with self._lock:
            self._power = powered
        if not powered:
            raise _SetupRefused(f"{self.port}: the arm reports no external power; plug in its 12 V supply")
        # Drop moves a previous session may have left queued (a board that did not reset on open).
        if detected == "3.x":
            self._command("M2000")
        else:
            reply = self._request("S1100", validate=_no_payload)
            if reply.error_code != 20:  # firmware < 4.5 lacks S1100; its queue was reset by the boot
                self._raise_for_error(reply, "S1100")
        self._command("M2400 S0")  # suction mode 0: the tool offsets the reachability check assumes
        self._command("M17")  # attach all motors
        self._command("M2122 V1")  # `@9 V0` when motion ends
        self._command(wire.build_command("M2120", V=self.report_interval_s))  # `@3` position reports
        self._command(f"M2231 V{int(self._pump_wanted)}")
        decimals = wire.DECIMALS[detected]
        commanded = (
            np.array(self._query_agreed("P2220", lambda tokens: tuple(wire.parse_xyz(tokens, decimals))))
            if detected == "3.x"
            else None
        )
        pose = self._confirmed_pose(after=time.monotonic(), expect=commanded)  # where the arm is, honestly
        with self._lock:
            self._v3_commanded = commanded
            self._last_pose = pose
            self._needs_init = False
            self._init_started = False

    def _shutdown_link(self, link: _Link | None, reason: str) -> None:
        if link is None:
            return
        link.closing = True
        with contextlib.suppress(Exception):
            link.serial.cancel_read()
        if link.reader is not None and link.reader is not threading.current_thread():
            link.reader.join(timeout=1.0)
        with contextlib.suppress(Exception):
            link.serial.close()
        with self._lock:
            if link.alive:
                link.reason = reason
                link.dead.set()
            if self._link is link:
                self._fail_pending_locked(f"{self.port}: {reason}")

    def _link_failed(self, link: _Link, reason: str) -> None:
        message = (
            f"{self.port}: serial link lost ({reason}); the port is re-opened on the next call. "
            f"Check the USB cable and that no other program opened {self.port}"
        )
        with self._lock:
            if not link.alive:
                return
            link.reason = reason
            link.dead.set()
            self._counts.link_faults += 1
            self._last_error = message
            told_someone = self._fail_pending_locked(message)
            self._fault_to_report = None if told_someone else message
        self._shutdown_link(link, reason)

    # ================================================================== requests
    def _command(self, command: str) -> None:
        self._raise_for_error(self._request(command, validate=_no_payload), command)

    def _query(self, command: str, parse: Callable[[tuple[str, ...]], T], timeout_s: float | None = None) -> T:
        reply = self._request(command, timeout_s, validate=parse)
        self._raise_for_error(reply, command)
        return parse(reply.payload)

    def _request(
        self,
        command: str,
        timeout_s: float | None = None,
        *,
        validate: Callable[[tuple[str, ...]], object] | None = None,
        gate_generation: int | None = None,
        while_booting: bool = False,
        resend: bool = True,
    ) -> wire.Reply:
        """Send one idempotent command and wait for a reply that parses; unanswered, it is asked again every
        `retry_interval_s` (a reply to any of its ids answers it), corrupted, at once."""
        budget = self.command_timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + budget
        pending = _Pending(command)
        try:
            self._transmit(pending, gate_generation, while_booting)
            next_send = time.monotonic() + self.retry_interval_s
            while True:
                now = time.monotonic()
                if now >= deadline:
                    break
                until = min(deadline, next_send) if resend else deadline
                if pending.arrived.wait(max(0.0, until - now)):
                    reply = self._take(pending, validate)
                    if reply is not None:
                        return reply
                    next_send = time.monotonic()  # corrupted: ask again now
                if resend and next_send <= time.monotonic() < deadline:
                    with self._lock:
                        self._counts.retries += 1
                    self._transmit(pending, gate_generation, while_booting)
                    next_send = time.monotonic() + self.retry_interval_s
        finally:
            self._finish(pending)
        with self._lock:
            self._counts.timeouts += 1
            ids = ", ".join(f"#{seq}" for seq in pending.seqs)
            message = (
                f"{self.port}: no reply to '{ids} {command}' within {budget:.2f} s (asked {len(pending.seqs)} "
                "time(s): the replies were lost, or the board is busy or rebooting); the link stays open"
            )
            self._last_error = message
        raise ArmError(message)

    def _transmit(
        self, pending: _Pending, gate_generation: int | None = None, while_booting: bool = False
    ) -> None:
        """Send `pending`'s command (again) under a fresh id."""
        command = pending.command
        link = self._link
        if link is None or not link.alive:
            with self._lock:
                self._fault_to_report = None
            if link is None or not self._wanted_open:
                raise ArmError(f"{self.port}: not connected ({link.reason if link else 'port not open'})")
            raise ArmError(f"{self.port}: serial link lost ({link.reason}); the port is re-opened on the next call")
        wire.format_request(0, command)  # validates the characters before an id is taken
        with self._lock:
            if pending.error is not None:
                raise pending.error
            if self._booting and not while_booting:
                # A booting board discards its input: say so now instead of timing out.
                raise ArmError(
                    f"{self.port}: '{command}' not sent, the board is rebooting ({self._last_error}); "
                    "it is re-initialised on the next call"
                )
            seq = self._seq.next(self._pending)
            pending.seqs.append(seq)
            self._pending[seq] = pending
        data = wire.format_request(seq, command)
        try:
            if gate_generation is None:
                self._write(link, data)
            else:
                with self._gate:
                    if self._stop_generation != gate_generation:
                        raise MoveInterrupted(f"{self.port}: '{command}' not sent: stop() was called")
                    self._write(link, data)
        except (serial.SerialException, OSError) as exc:
            self._link_failed(link, f"write failed: {exc}")
            with self._lock:
                self._fault_to_report = None  # this caller is told now
            raise ArmError(f"{self.port}: serial link lost while sending '{command}' ({exc})") from exc

    def _write(self, link: _Link, data: bytes) -> None:
        with self._write_lock:
            link.serial.write(data)

    def _finish(self, pending: _Pending) -> None:
        """Forget `pending`'s ids: replies that still come for them are late, never an answer to another."""
        with self._lock:
            for seq in pending.seqs:
                if self._pending.get(seq) is pending:
                    del self._pending[seq]

    def _take(
        self, pending: _Pending, validate: Callable[[tuple[str, ...]], object] | None = None
    ) -> wire.Reply | None:
        """The first reply received for `pending` that parses (and validates); None if all were corrupted."""
        with self._lock:
            texts = list(pending.texts)
            pending.texts.clear()
            error = pending.error
            if error is None:
                pending.arrived.clear()
        if error is not None:
            raise error
        for text in texts:
            try:
                reply = wire.parse_reply(pending.seqs[0], text)
                if validate is not None and reply.ok:
                    validate(reply.payload)
                return reply
            except wire.WireError as exc:
                with self._lock:
                    self._counts.garbled_lines += 1
                    self._last_error = f"corrupted reply to '{pending.command}' (not used, asked again): {exc}"
                    garbled = self._counts.garbled_lines
                    pending.garbled += 1
                if pending.garbled >= _GARBLE_LIMIT:
                    raise ArmError(
                        f"{self.port}: {pending.garbled} corrupted replies to '{pending.command}' (last: {exc}; "
                        f"{garbled} on this link); check the cable, its shielding and the baud rate "
                        f"({self.baudrate})"
                    ) from exc
        return None

    def _raise_for_error(self, reply: wire.Reply, command: str) -> None:
        if reply.ok:
            return
        hint = {
            20: f"; firmware {self._firmware or '?'} lacks this command",
            24: "; plug in the arm's 12 V supply",
            27: "; the motors were detached, they are re-attached on the next call",
        }.get(reply.error_code or 0, "")
        if reply.error_code == 27:
            with self._lock:
                self._needs_init = True
        raise ArmError(f"{self.port}: firmware answered {reply.describe_error()} to '{command}'{hint}")

    def _fail_pending_locked(self, message: str) -> bool:
        waiting = {id(pending): pending for pending in self._pending.values()}.values()
        self._pending.clear()
        for pending in waiting:
            ids = ", ".join(f"#{seq}" for seq in pending.seqs)
            pending.error = ArmError(f"{message} (while waiting for the reply to '{ids} {pending.command}')")
            pending.arrived.set()
        return bool(waiting)

    # ================================================================== reader thread
    def _read_loop(self, link: _Link) -> None:
        buffer = bytearray()
        port = link.serial
        while not link.closing:
            try:
                chunk = port.read(max(1, port.in_waiting))
            except (serial.SerialException, OSError, TypeError, AttributeError) as exc:
                # TypeError/AttributeError: pyserial's fd vanished under a concurrent close().
                if not link.closing:
                    self._link_failed(link, f"{type(exc).__name__}: {exc}")
                return
            if not chunk:
                continue
            buffer.extend(chunk)
            while True:
                ends = [i for i in (buffer.find(b"\n"), buffer.find(b"\r")) if i >= 0]
                if not ends:
                    break
                end = min(ends)
                line = bytes(buffer[:end]).decode("ascii", errors="replace")
                del buffer[: end + 1]
                try:
                    self._handle_line(line)
                except Exception as exc:  # a bug here must not silently kill the reader (all calls time out)
                    with self._lock:
                        self._counts.reader_errors += 1
                        self._last_error = f"reader error on line {line!r}: {type(exc).__name__}: {exc}"
            if len(buffer) > _MAX_LINE_BYTES:
                buffer.clear()
                with self._lock:
                    self._counts.junk_lines += 1

    def _handle_line(self, line: str) -> None:
        text = line.strip()
        if not text:
            return
        with self._lock:
            self._recent_lines.append(text)
            repeated, self._previous_line = text == self._previous_line, text
        found = wire.find_replies(text)
        if found:
            with self._lock:
                for seq, body in found:
                    pending = self._pending.pop(seq, None)
                    if pending is None:
                        # A repeated line, or a reply that came after its request was answered or gave up.
                        if seq in self._answered:
                            self._counts.duplicate_replies += 1
                        else:
                            self._counts.late_replies += 1
                        continue
                    self._answered.append(seq)
                    pending.texts.append(body)
                    pending.arrived.set()
            return
        if repeated and (wire.is_boot_line(text) or text.startswith(("@1", "@5"))):
            with self._lock:
                self._counts.duplicate_lines += 1  # a line sent twice is not a second reset or power event
            return
        event = wire.find_event(text)
        if event is not None:
            self._handle_event(event)
            return
        if wire.is_boot_line(text):
            with self._lock:
                if not self._booting:
                    self._board_reset_locked(text)
                    self._booting = True
                    self._ready.clear()
                elif not self._banner_seen:
                    self._counts.resets_on_open += 1  # the open itself reset the board (DTR)
                    self._boot_started_locked()
                self._banner_seen = True
            return
        with self._lock:
            if text.startswith("echo:Unknown command"):  # 3.x: the request never gets a `$n` reply
                self._counts.unknown_commands += 1
                self._last_error = f"firmware: {text}"
            else:
                self._counts.junk_lines += 1

    def _handle_event(self, event: wire.Event) -> None:
        now = time.monotonic()
        try:
            value = self._parse_event(event)
        except wire.WireError:
            with self._lock:
                if event.code in (1, 3, 5, 6, 9):
                    self._counts.garbled_lines += 1
                else:
                    self._counts.junk_lines += 1
            return
        with self._lock:
            if event.code == 3 and isinstance(value, np.ndarray):
                previous = self._report
                if (
                    previous is not None
                    and event.text == self._report_text
                    and now - previous[0] < 0.5 * self.report_interval_s
                ):
                    self._counts.duplicate_lines += 1  # one report sent twice is not two readings
                    return
                self._report, self._report_text = (now, value), event.text
                self._events.notify_all()
            elif event.code == 9 and value == 0:
                self._stopped_at = now
                self._events.notify_all()
            elif event.code == 6:
                self._tip = value != 0
            elif event.code == 5 and value == 0:
                self._power = False
                self._counts.power_lost += 1
                self._last_error = "external power lost (@5 V0)"
            elif event.code == 1 or (event.code == 5 and value == 1):
                self._ready_line_locked(event)
        if self.on_event is not None:
            try:
                self.on_event(event.text)
            except Exception as exc:  # the caller's handler must not kill the reader
                with self._lock:
                    self._last_error = f"on_event handler failed: {type(exc).__name__}: {exc}"

    def _parse_event(self, event: wire.Event) -> np.ndarray | int | None:
        """The payload of the events acted on, parsed strictly (a cut `@3` is not a position)."""
        if event.code == 3:
            dialect = self._dialect
            return None if dialect is None else wire.parse_report(event.tokens, wire.DECIMALS[dialect])
        if event.code == 1:
            if event.tokens:
                raise wire.WireError(f"ready line {event.text!r} has a payload")
            return None
        if event.code in (5, 9):
            return wire.parse_value(event.tokens, (0, 1))
        if event.code == 6:
            fields = event.tokens
            if len(fields) != 2 or fields[0] != "N0":
                raise wire.WireError(f"tip switch event {event.text!r} is not `@6 N0 V<0|1>`")
            return wire.parse_value(fields[1:], (0, 1))
        return None

    def _ready_line_locked(self, event: wire.Event) -> None:
        power = event.code == 5
        power_was = self._power
        boots_power = False
        if power:
            self._power = True
            # The first power report after a boot belongs to that boot, whenever it comes: 3.x checks power once
            # a second and may answer (a probe, the whole set-up) before it reports; 4.x reports it after `@1`.
            boots_power = not self._boot_power_seen and time.monotonic() - self._boot_at <= self.boot_timeout_s
            self._boot_power_seen = True
        if self._booting:
            self._booting = False  # the ready line of the boot we are waiting for (3.x: `@5 V1`)
        elif self._needs_init and not self._init_started:
            pass  # a repeat of the ready line that the next call acts on
        elif power and power_was is False:
            self._counts.power_restored += 1  # power came back without a reset: motors need re-attaching
            self._needs_init = True
        elif power and (boots_power or self._dialect != "3.x"):
            # The boot's own report (late, after the set-up began), or 4.x reporting power after its ready line:
            # nothing changed, power never went away.
            self._counts.boot_power_reports += 1
            return
        else:
            # `@1`, or 3.x `@5 V1` while power was on, whose banner was lost: the board did reset.
            self._board_reset_locked(event.text)
            self._boot_power_seen = power  # this `@5 V1` was that boot's report
        self._ready.set()

    def _board_reset_locked(self, line: str) -> None:
        self._counts.board_resets += 1
        self._boot_started_locked()
        self._needs_init = True
        self._init_started = False
        self._v3_commanded = None
        self._report = None
        self._motion_unsettled = False  # the reset stopped the motion and emptied the queue
        self._last_error = f"board reset detected ({line!r})"
        self._fail_pending_locked(f"{self.port}: the board reset ({line!r}); it is re-initialised on the next call")

    def _boot_started_locked(self) -> None:
        """A boot began now (the open's reset, a banner, a reset seen): its power report is still to come."""
        self._boot_at = time.monotonic()
        self._boot_power_seen = False


def _no_payload(tokens: tuple[str, ...]) -> None:
    """A move or setting is answered with a bare `ok`: a payload means another reply whose id was corrupted."""
    if tokens:
        raise wire.WireError(f"expected a bare `ok`, got payload {' '.join(tokens)!r}")


def _parse_moving(tokens: tuple[str, ...]) -> int:
    return wire.parse_value(tokens, (0, 1))


def _keep_dtr_up_on_close(port: serial.Serial) -> None:
    """POSIX: clear HUPCL so that closing the port leaves DTR up; the next open then raises no DTR edge and
    does not reset the Arduino (`stty -hupcl`). The first open of a device still resets it on Linux."""
    if termios is None:
        return
    try:
        attributes = termios.tcgetattr(port.fd)
        attributes[2] &= ~termios.HUPCL
        termios.tcsetattr(port.fd, termios.TCSANOW, attributes)
    except (AttributeError, OSError, termios.error):
        pass  # not a terminal (a pyserial URL, a socket): nothing to keep


def _mm(xyz: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.1f}" for v in xyz) + ") mm"
