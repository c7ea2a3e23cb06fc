"""`SerialArmBackend`: the uArm Swift Pro over its USB serial port (firmware 3.x and 4.x), as an `ArmBackend`.

Three parts, each in its own module: the request/reply channel (`uarm.serial_channel`: the port, one background
reader thread turning lines into replies matched to requests by their `#n` id, re-asking), the board session
(`uarm.serial_session`: open, boot, set-up, events `@1` ready, `@3` position reports, `@5` power, `@6` tip switch,
`@9` stopped, agreed readings) and move confirmation per firmware dialect (`uarm.serial_moves`). This class puts
them behind the `ArmBackend` calls. Public calls are serialised (the node drives them from one worker thread);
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
import threading
import time
from collections.abc import Callable

import numpy as np

from uarm import wire
from uarm.backend import ArmError, ArmRefused, MoveInterrupted
from uarm.kinematics import UnreachableError, check_reachable
from uarm.serial_channel import SerialCounters
from uarm.serial_moves import MAX_SPEED_MM_PER_S, MoveConfirmation, V3MoveConfirmation, V4MoveConfirmation
from uarm.serial_session import BoardSession

__all__ = ["DIALECTS", "MAX_SPEED_MM_PER_S", "SPEED_UNITS", "MoveInterrupted", "SerialArmBackend", "SerialCounters"]

DIALECTS = ("3.x", "4.x")
SPEED_UNITS = ("auto", "mm/min", "mm/s")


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
        self._session = BoardSession(
            self.port,
            self.baudrate,
            dialect=dialect,
            command_timeout_s=self.command_timeout_s,
            boot_timeout_s=self.boot_timeout_s,
            retry_interval_s=self.retry_interval_s,
            pose_tolerance_mm=self.pose_tolerance_mm,
            reconnect_attempts=self.reconnect_attempts,
            reconnect_backoff_s=self.reconnect_backoff_s,
            report_interval_s=self.report_interval_s,
            on_event=on_event,
        )
        self._channel = self._session.channel
        self._lock = self._session.lock
        limits = {
            "move_timeout_s": self.move_timeout_s,
            "move_margin_s": self.move_margin_s,
            "arrival_tolerance_mm": self.arrival_tolerance_mm,
        }
        self._moves: dict[str, MoveConfirmation] = {
            "3.x": V3MoveConfirmation(self._session, **limits),
            "4.x": V4MoveConfirmation(self._session, **limits),
        }
        self._op_lock = threading.RLock()  # one public operation at a time (stop and health excepted)

    # ================================================================== ArmBackend
    def connect(self) -> None:
        with self._op_lock:
            self._session.closed.clear()
            self._channel.wanted_open = True
            if self._channel.alive:
                if self._session.needs_init:
                    self._session.bring_up()
                return
            self._session.reconnect()

    def close(self) -> None:
        session, link = self._session, self._channel.link
        if link is not None and link.alive and session.dialect is not None and not session.booting:
            # Stop first: on 4.x a queued M2231 would otherwise wait for the running move to end.
            with contextlib.suppress(Exception):
                self._halt()
            with contextlib.suppress(Exception):
                session.command("M2231 V0")
        session.pump_wanted = False
        self._channel.wanted_open = False
        session.closed.set()
        self._channel.shutdown(link, "port closed by close()")

    def is_reachable(self, xyz_mm: np.ndarray) -> bool:
        try:
            target = self._wire_target(xyz_mm)
        except ArmRefused:
            return False
        dialect = self._session.dialect
        for each in (dialect,) if dialect is not None else DIALECTS:  # unknown yet: obey both
            try:
                check_reachable(target, each)
            except UnreachableError:
                return False
        return True

    def move_to(self, xyz_mm: np.ndarray, speed_mm_per_s: float) -> np.ndarray:
        target = self._wire_target(xyz_mm)
        speed = float(speed_mm_per_s)
        if not (math.isfinite(speed) and speed > 0):
            raise ArmRefused(f"speed must be a positive number of mm/s, got {speed_mm_per_s!r}")
        session = self._session
        with self._op_lock:
            session.ensure_ready()
            dialect = session.require_dialect()
            moves = self._moves[dialect]
            self._check_reachable(target, dialect)
            moves.check_path(target)
            speed = moves.speed_mm_per_s = moves.clamped_speed(speed)
            if session.motion_unsettled:
                self._halt()  # never queue a move behind one that may still be running
            generation = self._channel.stop_generation
            feed = speed * 60.0 if self._speed_unit(dialect) == "mm/min" else speed
            command = wire.build_command("G0", X=target[0], Y=target[1], Z=target[2], F=feed)
            try:
                return moves.execute(target, command, generation)
            except ArmRefused:
                raise
            except MoveInterrupted:
                with self._lock:
                    session.counters.interrupted_moves += 1
                    session.v3_commanded = None
                raise
            except ArmError:
                with self._lock:
                    session.motion_unsettled = True
                with contextlib.suppress(ArmError):
                    self._halt()
                raise

    def position_mm(self) -> np.ndarray:
        session = self._session
        with self._op_lock:
            session.ensure_ready()
            with self._lock:
                expect = None if session.last_pose is None or session.motion_unsettled else session.last_pose.copy()
            return session.confirmed_pose(after=time.monotonic() - 1.5 * self.report_interval_s, expect=expect)

    def set_pump(self, on: bool) -> None:
        with self._op_lock:
            self._session.ensure_ready()
            self._session.pump_wanted = bool(on)  # before sending: a reset in between re-applies it
            self._session.command(f"M2231 V{int(bool(on))}")

    def pump_status(self) -> int:
        with self._op_lock:
            self._session.ensure_ready()
            return self._session.query_agreed("P2231", lambda tokens: wire.parse_value(tokens, (0, 1, 2)))

    def stop(self) -> None:
        """Thread-safe; does not wait for the operation lock, so it reaches the arm while `move_to` blocks.

        Never raises (the node calls it from its watchdog, services and shutdown): a stop that could not be
        delivered is counted in `health()` as `stop_failures` with the reason in `last_error`, and the next
        `move_to` stops the arm before it sends anything."""
        self._channel.count_stop()
        with self._lock:
            self._session.counters.stops += 1
        try:
            self._deliver_stop()
        finally:
            with self._lock:  # the waiting move looks at the arm now, not at its deadline
                for moves in self._moves.values():
                    moves.wake()

    def _deliver_stop(self) -> None:
        channel = self._channel
        link = channel.link
        if link is None or not link.alive:
            if channel.wanted_open:
                with self._lock:
                    self._session.counters.stop_failures += 1
                    channel.last_error = (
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
            self._session.counters.stop_failures += 1
            channel.last_error = f"stop not confirmed: {problem}"

    def counters(self) -> SerialCounters:
        """A copy of the counters (``health()`` carries them too, as strings)."""
        with self._lock:
            return dataclasses.replace(self._session.counters)

    def health(self) -> dict[str, str]:
        session = self._session
        with self._lock:
            report_age = "none" if session.report is None else f"{time.monotonic() - session.report[0]:.3f}"
            values = {
                "backend": "uarm-serial",
                "port": self.port,
                "connected": "true" if self._channel.alive else "false",
                "state": session.state(),
                "dialect": session.dialect or "unknown",
                "firmware": session.firmware or "unknown",
                "speed_units": self._speed_unit(session.dialect) if session.dialect else self.speed_units,
                "pump_wanted": "on" if session.pump_wanted else "off",
                "tip_switch": {None: "unknown", True: "pressed", False: "released"}[session.tip],
                "external_power": {None: "unknown", True: "on", False: "off"}[session.power],
                "last_report_age_s": report_age,
                "last_error": self._channel.last_error,
            }
            values.update({name: str(count) for name, count in dataclasses.asdict(session.counters).items()})
        return values

    # ================================================================== helpers
    def _halt(self) -> None:
        """Stop motion and drop queued moves, in the dialect's words (nothing before the dialect is known)."""
        with self._lock:
            dialect = self._session.dialect
        if dialect is not None:
            self._moves[dialect].halt()

    def _check_reachable(self, target: np.ndarray, dialect: str) -> None:
        """Raise ArmRefused unless the firmware's own rules accept the target (checked before sending)."""
        try:
            check_reachable(target, dialect)
        except UnreachableError as exc:
            with self._lock:
                self._session.counters.refusals += 1
            raise ArmRefused(f"{self.port}: not sent: {exc}") from exc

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
