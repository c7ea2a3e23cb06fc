"""`SerialArmBackend`: the uArm Swift Pro over its USB serial port (firmware 3.x and 4.x), as an `ArmBackend`.

One background reader thread per open port turns lines into replies (matched to requests by their `#n` id)
and events (`@1` ready, `@3` position reports, `@5` power, `@6` tip switch, `@9` stopped); callers block on
their own reply with a timeout. Public calls are serialised (the node drives them from one worker thread);
`stop()` and `health()` may be called from any thread at any time. Protocol facts and failure modes:
`shared/reference/uarm_and_real_robot_rl.md` sections 1 and 4.

Faults and what the caller sees:
- reply lost: `ArmError` after `command_timeout_s` (counted); the link stays up and the next call works;
- reply corrupted (its id survived): re-asked up to `_GARBLE_RETRIES` times. Every command this backend
  sends is idempotent (absolute moves, setters, queries), so asking again cannot double an action;
- duplicated or late replies: ignored (counted), they never satisfy a later request;
- board reset (banner / `@1` mid-session): waiting calls fail with `ArmError`; the next call waits for the
  ready line and re-initialises (motors, suction mode, reports, pump state);
- port vanished (`SerialException`/`OSError`): the call in progress, or else the next call, raises `ArmError`
  naming the fault once; the call after that re-opens the same path with bounded backoff.
"""

from __future__ import annotations

import contextlib
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np
import serial

from uarm import wire
from uarm.backend import ArmError, ArmRefused, MoveInterrupted
from uarm.kinematics import (
    UnreachableError,
    check_reachable,
    forward_kinematics,
    min_radius_mm,
    segment_clears_base,
)

T = TypeVar("T")

DIALECTS = ("3.x", "4.x")
SPEED_UNITS = ("auto", "mm/min", "mm/s")
_READ_POLL_S = 0.05  # reader wake-up period: how quickly it notices close()
_V3_IDLE_POLL_S = 0.05  # M2200 polling period on 3.x (an `@9 V0` event wakes the poll early)
_GARBLE_RETRIES = 2
_MAX_BACKOFF_S = 2.0
_MAX_LINE_BYTES = 1024  # a "line" longer than any reply is noise without a terminator
_RECENT_IDS = 64
_REFUSAL_CODES = {"3.x": (22, 26), "4.x": (22,)}  # V3 E26 = path through the base ("routine unavailable")


@dataclass
class _Pending:
    seq: int
    command: str
    done: threading.Event = field(default_factory=threading.Event)
    text: str | None = None
    error: ArmError | None = None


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
        reconnect_attempts: int = 5,
        reconnect_backoff_s: float = 0.25,
        speed_units: str = "auto",
        report_interval_s: float = 0.1,
        on_event: Callable[[str], None] | None = None,
    ) -> None:
        """`dialect`: "3.x" or "4.x" to insist on a firmware family (connect fails if `P2203` disagrees),
        None to detect it. `speed_units`: how `F` is written; "auto" uses mm/min on 3.x (Marlin feed) and
        mm/s on 4.x (the protocol PDF's 0..200). `report_interval_s`: period of `@3` reports (`M2120`),
        the measured pose on 3.x. `on_event`: called from the reader thread with every `@` line."""
        if dialect not in (None, *DIALECTS):
            raise ValueError(f"dialect must be one of {DIALECTS} or None (detect), got {dialect!r}")
        if speed_units not in SPEED_UNITS:
            raise ValueError(f"speed_units must be one of {SPEED_UNITS}, got {speed_units!r}")
        for name, value in (
            ("command_timeout_s", command_timeout_s),
            ("move_timeout_s", move_timeout_s),
            ("boot_timeout_s", boot_timeout_s),
            ("report_interval_s", report_interval_s),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value}")
        if reconnect_attempts < 1 or reconnect_backoff_s < 0:
            raise ValueError("reconnect_attempts must be >= 1 and reconnect_backoff_s >= 0")
        self.port = str(port)
        self.baudrate = int(baudrate)
        self.command_timeout_s = float(command_timeout_s)
        self.move_timeout_s = float(move_timeout_s)
        self.boot_timeout_s = float(boot_timeout_s)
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
        self._stopped_at = 0.0  # monotonic time of the last `@9 V0`
        self._stop_generation = 0
        self._stop_done = threading.Event()  # clear while stop() is halting the arm
        self._stop_done.set()
        self._motion_unsettled = False  # a move ended abnormally and may still be running
        self._tip: bool | None = None
        self._power: bool | None = None
        self._last_error = ""
        self._recent_lines: deque[str] = deque(maxlen=8)
        self._counts = dict.fromkeys(
            (
                "timeouts",
                "garbled_lines",
                "junk_lines",
                "duplicate_replies",
                "late_replies",
                "board_resets",
                "power_restored",
                "power_lost",
                "link_faults",
                "reconnects",
                "refusals",
                "firmware_refusals",
                "moves",
                "interrupted_moves",
                "stops",
                "stop_failures",
                "unknown_commands",
                "report_fallbacks",
                "reader_errors",
            ),
            0,
        )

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
                    self._counts["interrupted_moves"] += 1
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
            if self._require_dialect() == "4.x":
                return self._query("P2220", wire.parse_xyz)
            now = time.monotonic()
            with self._lock:
                report = self._report
            if report is not None and now - report[0] <= 1.5 * self.report_interval_s:
                return report[1].copy()
            return self._measured_pose(after=now)

    def set_pump(self, on: bool) -> None:
        with self._op_lock:
            self._ensure_ready()
            self._pump_wanted = bool(on)  # before sending: a reset in between re-applies it
            self._command(f"M2231 V{int(bool(on))}")

    def pump_status(self) -> int:
        with self._op_lock:
            self._ensure_ready()
            return self._query("P2231", lambda tokens: wire.parse_value(tokens, (0, 1, 2)))

    def stop(self) -> None:
        """Thread-safe; does not wait for the operation lock, so it reaches the arm while `move_to` blocks.

        Never raises (the node calls it from its watchdog, services and shutdown): a stop that could not be
        delivered is counted in `health()` as `stop_failures` with the reason in `last_error`, and the next
        `move_to` stops the arm before it sends anything."""
        with self._gate:
            self._stop_generation += 1
        self._stop_done.clear()
        try:
            self._deliver_stop()
        finally:
            self._stop_done.set()

    def _deliver_stop(self) -> None:
        with self._lock:
            self._counts["stops"] += 1
            # A move waiting for its reply (4.x answers a move when it ends; the reply may be lost) ends now,
            # so the caller learns of the stop at once and the operation lock is free for the pump off.
            for pending in [p for p in self._pending.values() if p.command.startswith("G0")]:
                del self._pending[pending.seq]
                pending.error = MoveInterrupted(f"{self.port}: '{pending.command}' interrupted by stop()")
                pending.done.set()
        link = self._link
        if link is None or not link.alive:
            if self._wanted_open:
                with self._lock:
                    self._counts["stop_failures"] += 1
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
            self._counts["stop_failures"] += 1
            self._last_error = f"stop not confirmed: {problem}"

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
            values.update({name: str(count) for name, count in self._counts.items()})
        return values

    # ================================================================== moves
    def _execute_move(self, target: np.ndarray, command: str, dialect: str, generation: int) -> np.ndarray:
        started = time.monotonic()
        with self._lock:
            self._counts["moves"] += 1
        # 4.x answers a move only once the arm is idle again; 3.x as soon as the planner accepted it.
        timeout = self.move_timeout_s if dialect == "4.x" else self.command_timeout_s
        try:
            reply = self._request(command, timeout, gate_generation=generation)
        except MoveInterrupted as exc:  # stop() ended the wait (or came before the send): say where the arm is
            raise MoveInterrupted(str(exc), self._pose_after_stop()) from None
        if reply.error_code in _REFUSAL_CODES[dialect]:
            with self._lock:
                self._counts["firmware_refusals"] += 1
                self._counts["refusals"] += 1
            raise ArmRefused(
                f"{self.port}: firmware {self._firmware} refused the move to {_mm(target)}: {reply.describe_error()};"
                " its reachability check disagrees with the host's at the workspace boundary, choose a target "
                "further inside"
            )
        self._raise_for_error(reply, command)
        done_at = time.monotonic()
        if dialect == "3.x":
            with self._lock:
                self._v3_commanded = target.copy()
            done_at = self._wait_v3_idle(started + self.move_timeout_s)
        measured = self._measured_pose(after=done_at)
        if self._stop_generation != generation:
            raise MoveInterrupted(
                f"{self.port}: move to {_mm(target)} interrupted by stop(); the arm stopped at {_mm(measured)}",
                measured,
            )
        return measured

    def _pose_after_stop(self) -> np.ndarray | None:
        """The measured pose once stop() has halted the arm, or None if the arm does not answer."""
        self._stop_done.wait(4.0 * self.command_timeout_s)
        try:
            return self._measured_pose(after=time.monotonic())
        except ArmError:
            return None

    def _wait_v3_idle(self, deadline: float) -> float:
        """3.x: poll `M2200` until it reports V0; an `@9 V0` event ends the wait between polls early."""
        while True:
            with self._lock:
                stopped_before = self._stopped_at
            moving = self._query("M2200", lambda tokens: wire.parse_value(tokens, (0, 1)))
            if not moving:
                return time.monotonic()
            if time.monotonic() > deadline:
                raise ArmError(
                    f"{self.port}: the move did not finish within move_timeout_s={self.move_timeout_s} s "
                    "(M2200 still reports moving); it is being stopped. Lower the distance or raise the speed"
                )
            with self._events:
                if self._stopped_at == stopped_before:
                    self._events.wait(timeout=_V3_IDLE_POLL_S)

    def _measured_pose(self, after: float) -> np.ndarray:
        """The arm's pose measured after `after` (monotonic s). 4.x P2220 reads the encoders; 3.x P2220
        answers the commanded target, so 3.x uses an `@3` report, or the joint angles (P2200) if none came."""
        if self._require_dialect() == "4.x":
            return self._query("P2220", wire.parse_xyz)
        wait_s = 3.0 * self.report_interval_s + _READ_POLL_S
        with self._events:
            fresh = self._events.wait_for(lambda: self._report is not None and self._report[0] > after, timeout=wait_s)
            if fresh:
                assert self._report is not None
                return self._report[1].copy()
            self._counts["report_fallbacks"] += 1
        return forward_kinematics(self._query("P2200", wire.parse_angles))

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
                self._counts["refusals"] += 1
            raise ArmRefused(f"{self.port}: not sent: {exc}") from exc
        if dialect != "3.x":
            return
        # 3.x also refuses (E26) a straight path that passes too close to the base axis.
        start = self._v3_commanded
        if start is None:
            start = self._query("P2220", wire.parse_xyz)
            with self._lock:
                self._v3_commanded = start
        clearance = min_radius_mm(float(target[2]), dialect)
        if not segment_clears_base(start, target, clearance):
            with self._lock:
                self._counts["refusals"] += 1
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
        delay = self.reconnect_backoff_s
        last: ArmError | None = None
        for attempt in range(1, self.reconnect_attempts + 1):
            try:
                self._open()
                self._bring_up()
            except ArmError as exc:
                last = exc
                self._shutdown_link(self._link, f"connect attempt {attempt} failed")
                if attempt == self.reconnect_attempts or self._closed.wait(delay):
                    break
                delay = min(max(2.0 * delay, 0.05), _MAX_BACKOFF_S)
                continue
            with self._lock:
                if self._ever_connected:
                    self._counts["reconnects"] += 1
                self._ever_connected = True
            return
        raise ArmError(f"{self.port}: could not connect to the arm after {attempt} attempt(s): {last}") from last

    def _open(self) -> None:
        self._shutdown_link(self._link, "re-opening")
        with self._lock:
            self._booting = True  # opening the port toggles DTR, which resets the board
            self._needs_init = True
            self._init_started = False
            self._ready.clear()
            self._report = None
            self._v3_commanded = None
            self._motion_unsettled = False
            self._recent_lines.clear()
            if self._configured_dialect is None:
                self._dialect = None  # re-detected: the board on this path may have been re-flashed
        try:
            port = serial.Serial(self.port, self.baudrate, timeout=_READ_POLL_S, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise ArmError(
                f"{self.port}: cannot open the serial port ({exc}). Check that the arm is plugged in and "
                f"switched on, that the path exists (ls -l {self.port}), that you may open it (dialout group), "
                "and that no other program (uArm Studio, another node) holds it"
            ) from exc
        link = _Link(port)
        self._link = link
        link.reader = threading.Thread(target=self._read_loop, args=(link,), name="uarm-serial-reader", daemon=True)
        link.reader.start()

    def _bring_up(self) -> None:
        """Wait for the ready line of a (re)booting board, then initialise it."""
        if not self._ready.wait(self.boot_timeout_s):
            # The ready line was lost, or this board does not reset on open: ask it directly.
            try:
                self._request("P2203", self.command_timeout_s, while_booting=True)
            except ArmError as exc:
                with self._lock:
                    seen = list(self._recent_lines)
                raise ArmError(
                    f"{self.port}: no ready line ('@1' from firmware 4.x, '@5 V1' from 3.x) within "
                    f"boot_timeout_s={self.boot_timeout_s} s of the board's reset, and no answer to P2203 ({exc}). "
                    f"Lines received: {seen or 'none'}. Check the arm's power switch and 12 V supply, the baud "
                    f"rate ({self.baudrate}), that the port is the arm's, and raise boot_timeout_s for a slow boot"
                ) from exc
            with self._lock:
                self._booting = False
                self._ready.set()
        self._initialise()

    def _initialise(self) -> None:
        with self._lock:
            self._init_started = True
        version = self._query("P2203", wire.parse_version)
        try:
            detected = wire.dialect_of_version(version)
        except ValueError as exc:
            raise ArmError(f"{self.port}: {exc}") from exc
        firmware = "V" + ".".join(map(str, version))
        if self._configured_dialect is not None and detected != self._configured_dialect:
            raise ArmError(
                f"{self.port}: the arm runs firmware {firmware} (dialect {detected}) but dialect="
                f"{self._configured_dialect!r} was configured; set dialect=None to detect it, or flash the firmware"
            )
        with self._lock:
            self._dialect, self._firmware = detected, firmware
        powered = self._query("P2234", lambda tokens: wire.parse_value(tokens, (0, 1))) == 1
        with self._lock:
            self._power = powered
        if not powered:
            raise ArmError(f"{self.port}: the arm reports no external power; plug in its 12 V supply")
        # Drop moves a previous session may have left queued (a board that did not reset on open).
        if detected == "3.x":
            self._command("M2000")
        else:
            reply = self._request("S1100")
            if reply.error_code != 20:  # firmware < 4.5 lacks S1100; its queue was reset by the boot
                self._raise_for_error(reply, "S1100")
        self._command("M2400 S0")  # suction mode 0: the tool offsets the reachability check assumes
        self._command("M17")  # attach all motors
        self._command("M2122 V1")  # `@9 V0` when motion ends
        self._command(wire.build_command("M2120", V=self.report_interval_s))  # `@3` position reports
        self._command(f"M2231 V{int(self._pump_wanted)}")
        commanded = self._query("P2220", wire.parse_xyz) if detected == "3.x" else None
        with self._lock:
            self._v3_commanded = commanded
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
            self._counts["link_faults"] += 1
            self._last_error = message
            told_someone = self._fail_pending_locked(message)
            self._fault_to_report = None if told_someone else message
        self._shutdown_link(link, reason)

    # ================================================================== requests
    def _command(self, command: str) -> None:
        self._raise_for_error(self._request(command), command)

    def _query(self, command: str, parse: Callable[[tuple[str, ...]], T]) -> T:
        reply = self._request(command, validate=parse)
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
    ) -> wire.Reply:
        """Send one command and wait for its reply; a corrupted reply is asked for again."""
        timeout = self.command_timeout_s if timeout_s is None else timeout_s
        problem: wire.WireError | None = None
        for _ in range(_GARBLE_RETRIES + 1):
            pending = self._send(command, gate_generation, while_booting)
            try:
                reply = self._await(pending, timeout)
                if validate is not None and reply.ok:
                    validate(reply.payload)
                return reply
            except wire.WireError as exc:
                problem = exc
                with self._lock:
                    self._counts["garbled_lines"] += 1
                    self._last_error = f"garbled reply to '{command}': {exc}"
        raise ArmError(
            f"{self.port}: {_GARBLE_RETRIES + 1} corrupted replies in a row to '{command}' (last: {problem}); "
            f"check the cable, its shielding and the baud rate ({self.baudrate})"
        )

    def _send(self, command: str, gate_generation: int | None, while_booting: bool = False) -> _Pending:
        link = self._link
        if link is None or not link.alive:
            with self._lock:
                self._fault_to_report = None
            if link is None or not self._wanted_open:
                raise ArmError(f"{self.port}: not connected ({link.reason if link else 'port not open'})")
            raise ArmError(f"{self.port}: serial link lost ({link.reason}); the port is re-opened on the next call")
        data = wire.format_request(0, command)  # validates the characters before an id is taken
        with self._lock:
            if self._booting and not while_booting:
                # A booting board discards its input: say so now instead of timing out.
                raise ArmError(
                    f"{self.port}: '{command}' not sent, the board is rebooting ({self._last_error}); "
                    "it is re-initialised on the next call"
                )
            seq = self._seq.next(self._pending)
            pending = _Pending(seq, command)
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
            self._forget(seq)
            self._link_failed(link, f"write failed: {exc}")
            with self._lock:
                self._fault_to_report = None  # this caller is told now
            raise ArmError(f"{self.port}: serial link lost while sending '{command}' ({exc})") from exc
        except MoveInterrupted:
            self._forget(seq)
            raise
        return pending

    def _write(self, link: _Link, data: bytes) -> None:
        with self._write_lock:
            link.serial.write(data)

    def _forget(self, seq: int) -> None:
        with self._lock:
            self._pending.pop(seq, None)

    def _await(self, pending: _Pending, timeout_s: float) -> wire.Reply:
        if not pending.done.wait(timeout_s):
            with self._lock:
                if self._pending.pop(pending.seq, None) is not None:
                    self._counts["timeouts"] += 1
                    message = (
                        f"{self.port}: no reply to '#{pending.seq} {pending.command}' within {timeout_s:.2f} s (the "
                        "reply was lost, or the board is busy or rebooting); the link stays open"
                    )
                    self._last_error = message
                    raise ArmError(message)
            # The reply (or a failure) landed between the wait's timeout and taking the lock.
        if pending.error is not None:
            raise pending.error
        assert pending.text is not None
        return wire.parse_reply(pending.seq, pending.text)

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
        waiting = list(self._pending.values())
        self._pending.clear()
        for pending in waiting:
            pending.error = ArmError(f"{message} (while waiting for the reply to '#{pending.seq} {pending.command}')")
            pending.done.set()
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
                        self._counts["reader_errors"] += 1
                        self._last_error = f"reader error on line {line!r}: {type(exc).__name__}: {exc}"
            if len(buffer) > _MAX_LINE_BYTES:
                buffer.clear()
                with self._lock:
                    self._counts["junk_lines"] += 1

    def _handle_line(self, line: str) -> None:
        text = line.strip()
        if not text:
            return
        with self._lock:
            self._recent_lines.append(text)
        found = wire.find_reply(text)
        if found is not None:
            seq, body = found
            with self._lock:
                pending = self._pending.pop(seq, None)
                if pending is None:
                    # A repeated line, or a reply that came after its request timed out.
                    self._counts["duplicate_replies" if seq in self._answered else "late_replies"] += 1
                    return
                self._answered.append(seq)
                pending.text = body
            pending.done.set()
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
            return
        with self._lock:
            if text.startswith("echo:Unknown command"):  # 3.x: the request never gets a `$n` reply
                self._counts["unknown_commands"] += 1
                self._last_error = f"firmware: {text}"
            else:
                self._counts["junk_lines"] += 1

    def _handle_event(self, event: wire.Event) -> None:
        now = time.monotonic()
        try:
            fields = wire.parse_fields(event.tokens)
        except wire.WireError:
            with self._lock:
                self._counts["garbled_lines" if event.code == 3 else "junk_lines"] += 1
            return
        with self._lock:
            if event.code == 3 and {"X", "Y", "Z"} <= fields.keys():
                self._report = (now, np.array([fields["X"], fields["Y"], fields["Z"]]))
                self._events.notify_all()
            elif event.code == 9 and fields.get("V") == 0.0:
                self._stopped_at = now
                self._events.notify_all()
            elif event.code == 6 and "V" in fields:
                self._tip = fields["V"] != 0.0
            elif event.code == 5 and fields.get("V") == 0.0:
                self._power = False
                self._counts["power_lost"] += 1
                self._last_error = "external power lost (@5 V0)"
            elif event.code == 1 or (event.code == 5 and fields.get("V") == 1.0):
                self._ready_line_locked(event)
        if self.on_event is not None:
            try:
                self.on_event(event.text)
            except Exception as exc:  # the caller's handler must not kill the reader
                with self._lock:
                    self._last_error = f"on_event handler failed: {type(exc).__name__}: {exc}"

    def _ready_line_locked(self, event: wire.Event) -> None:
        power = event.code == 5
        if power:
            self._power = True
        if self._booting:
            self._booting = False
        elif self._needs_init and not self._init_started:
            pass  # a repeat of the ready line that the next call acts on
        elif power:
            self._counts["power_restored"] += 1  # 3.x without a reset: motors need re-attaching
            self._needs_init = True
        else:
            self._board_reset_locked(event.text)  # `@1` whose banner was lost: the board did reset
        self._ready.set()

    def _board_reset_locked(self, line: str) -> None:
        self._counts["board_resets"] += 1
        self._needs_init = True
        self._init_started = False
        self._v3_commanded = None
        self._report = None
        self._motion_unsettled = False  # the reset stopped the motion and emptied the queue
        self._last_error = f"board reset detected ({line!r})"
        self._fail_pending_locked(f"{self.port}: the board reset ({line!r}); it is re-initialised on the next call")


def _mm(xyz: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.1f}" for v in xyz) + ") mm"
