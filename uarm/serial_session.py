"""The uArm board session: open the port, wait for the boot, set the board up, follow its events and resets.

The board is ready when its ready line comes (`@1` from 4.x, `@5 V1` from 3.x) or it answers `P2203`; the set-up
detects the dialect, checks power, drops queued moves, sets suction mode, motors, reports and the pump, and measures
where the arm is. A reset (banner, or a ready line without one mid-session) fails the waiting requests and the
next call sets the board up again. `@5 V1` is a power event: it repeats the set-up only when power had been seen
to go away, and the first one after a boot (within `boot_timeout_s`) belongs to that boot whenever it comes.

Values read from the board are used only when two independent sources agree: `query_agreed` asks twice,
`confirmed_pose` takes a reading that agrees with the expected pose or with the reading before it. The session's
state lives under the channel's lock (the reader thread changes it).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TypeVar

import numpy as np

from uarm import wire
from uarm.backend import ArmError
from uarm.kinematics import forward_kinematics
from uarm.serial_channel import READ_POLL_S, Pending, SerialChannel, SetupRefused, no_payload

T = TypeVar("T")

_READY_GRACE_S = 0.3  # wait this long for a ready line before probing the board with P2203
# Silent this long after an open, the board did not reset (or its banner was lost): probe it. Until then it may
# sit in its bootloader, which must not be sent bytes (an Arduino Mega's stk500v2 loader stays in it).
_BOOT_QUIET_S = 1.5
_AGREEMENT_READS = 6  # readings tried before concluding that no two agree
_MAX_BACKOFF_S = 2.0


class BoardSession:
    """One board over one `SerialChannel`: its boot, set-up, events and agreed readings."""

    def __init__(
        self,
        port: str,
        baudrate: int,
        *,
        dialect: str | None,
        command_timeout_s: float,
        boot_timeout_s: float,
        retry_interval_s: float,
        pose_tolerance_mm: float,
        reconnect_attempts: int,
        reconnect_backoff_s: float,
        report_interval_s: float,
        on_event: Callable[[str], None] | None,
    ) -> None:
        self.channel = SerialChannel(
            port,
            baudrate,
            command_timeout_s=command_timeout_s,
            retry_interval_s=retry_interval_s,
            on_line=self._handle_line,
            refuse_send=self._refuse_send_locked,
        )
        self.port = port
        self.lock = self.channel.lock
        self.counters = self.channel.counters
        self.events = threading.Condition(self.lock)  # notified on `@3` and `@9`
        self.boot_timeout_s = boot_timeout_s
        self.retry_interval_s = retry_interval_s
        self.pose_tolerance_mm = pose_tolerance_mm
        self.reconnect_attempts = reconnect_attempts
        self.reconnect_backoff_s = reconnect_backoff_s
        self.report_interval_s = report_interval_s
        self.on_event = on_event
        self.configured_dialect = dialect
        self.closed = threading.Event()  # interrupts reconnect backoff on close()
        self.ready = threading.Event()
        self.booting = False
        self.needs_init = True
        self.dialect: str | None = dialect
        self.firmware = ""
        self.pump_wanted = False
        self.tip: bool | None = None
        self.power: bool | None = None
        self.report: tuple[float, np.ndarray] | None = None  # (monotonic time, xyz) of the last `@3`
        self.last_pose: np.ndarray | None = None  # the last confirmed measured pose
        self.stopped_at = 0.0  # monotonic time of the last `@9 V0`
        self.v3_commanded: np.ndarray | None = None  # what V3's P2220 answers: the last accepted target
        self.motion_unsettled = False  # a move ended abnormally and may still be running
        self._banner_seen = False
        self._opened_at = 0.0
        self._boot_at = 0.0  # monotonic time the last boot began (open, banner, reset seen)
        self._boot_power_seen = True  # whether that boot's `@5 V1` came
        self._init_started = False
        self._ever_connected = False
        self._report_text = ""

    # ================================================================== lifecycle
    def ensure_ready(self) -> None:
        """Before every call: tell a link fault once, then re-open the port, or finish a pending set-up."""
        channel = self.channel
        if not channel.wanted_open:
            raise ArmError(f"{self.port}: not connected; call connect() first")
        if not channel.alive:
            with self.lock:
                fault, channel.fault_to_report = channel.fault_to_report, None
            if fault is not None:
                raise ArmError(fault)  # tell the caller once; the next call re-opens the port
            self.reconnect()
            return
        if self.needs_init:
            self.bring_up()

    def reconnect(self) -> None:
        """Open the port (if it is not open) and bring the board up. A set-up that fails on a live port is
        tried again on the same port: re-opening would reset the board and lose nothing but time."""
        delay = self.reconnect_backoff_s
        last: ArmError | None = None
        for attempt in range(1, self.reconnect_attempts + 1):
            try:
                if not self.channel.alive:
                    self._open()
                self.bring_up()
            except SetupRefused:
                self.channel.shutdown(self.channel.link, "connect refused")
                raise
            except ArmError as exc:
                last = exc
                if attempt == self.reconnect_attempts or self.closed.wait(delay):
                    break
                delay = min(max(2.0 * delay, 0.05), _MAX_BACKOFF_S)
                continue
            with self.lock:
                if self._ever_connected:
                    self.counters.reconnects += 1
                self._ever_connected = True
            return
        self.channel.shutdown(self.channel.link, f"connect failed after {attempt} attempt(s)")
        raise ArmError(f"{self.port}: could not connect to the arm after {attempt} attempt(s): {last}") from last

    def _open(self) -> None:
        self.channel.shutdown(self.channel.link, "re-opening")
        with self.lock:
            self.booting = True  # until a ready line or an answer: the open may have reset the board
            self._banner_seen = False
            self._opened_at = time.monotonic()
            self._boot_started_locked()  # the open may reset the board
            self.needs_init = True
            self._init_started = False
            self.ready.clear()
            self.report = None
            self.last_pose = None
            self.v3_commanded = None
            self.motion_unsettled = False
            self.channel.forget_lines_locked()
            if self.configured_dialect is None:
                self.dialect = None  # re-detected: the board on this path may have been re-flashed
        self.channel.open_port()

    def bring_up(self) -> None:
        """Wait for the ready line of a (re)booting board, then initialise it."""
        self._await_ready()
        self._initialise()

    def _await_ready(self) -> None:
        """The board is ready when its ready line comes or it answers P2203. The ready line may be lost, and a
        board that did not reset on this open prints none: probe it, once its firmware runs (a banner line came)
        or after `_BOOT_QUIET_S` of silence."""
        deadline = time.monotonic() + self.boot_timeout_s
        problem = ArmError("not asked: the board was silent since the open and may still be in its bootloader")
        while not self.ready.wait(max(0.0, min(_READY_GRACE_S, deadline - time.monotonic()))):
            with self.lock:
                firmware_running = self._banner_seen or time.monotonic() - self._opened_at >= _BOOT_QUIET_S
            if time.monotonic() >= deadline:
                with self.lock:
                    seen = list(self.channel.recent_lines)
                raise ArmError(
                    f"{self.port}: no ready line ('@1' from firmware 4.x, '@5 V1' from 3.x) within "
                    f"boot_timeout_s={self.boot_timeout_s} s of the board's reset, and no answer to P2203 "
                    f"({problem}). Lines received: {seen or 'none'}. Check the arm's power switch and 12 V supply, "
                    f"the baud rate ({self.channel.baudrate}), that the port is the arm's, and raise boot_timeout_s "
                    "for a slow boot"
                )
            if not firmware_running:
                continue
            if self._probe(min(self.retry_interval_s, deadline - time.monotonic())):
                with self.lock:
                    self.booting = False
                    self.ready.set()
            else:
                problem = ArmError("the probe went unanswered")

    def _probe(self, budget_s: float) -> bool:
        """Ask P2203 once; True if any reply came (even a corrupted one: the board is up). Ends early when the
        ready line arrives meanwhile. A probe of a booting board is expected to go unanswered: not a timeout."""
        pending = Pending("P2203")
        deadline = time.monotonic() + max(0.05, budget_s)
        try:
            self.channel.transmit(pending, while_booting=True)
            while time.monotonic() < deadline and not self.ready.is_set():
                if pending.arrived.wait(min(READ_POLL_S, max(0.0, deadline - time.monotonic()))):
                    with self.lock:
                        if pending.error is not None:
                            raise pending.error
                    return True
        finally:
            self.channel.finish(pending)
        return self.ready.is_set()

    def _initialise(self) -> None:
        """Set the board up; every step is asked again on this port when its reply is lost."""
        with self.lock:
            self._init_started = True
        version = self.query_agreed("P2203", wire.parse_version)
        try:
            detected = wire.dialect_of_version(version)
        except ValueError as exc:
            raise SetupRefused(f"{self.port}: {exc}") from exc
        firmware = "V" + ".".join(map(str, version))
        if self.configured_dialect is not None and detected != self.configured_dialect:
            raise SetupRefused(
                f"{self.port}: the arm runs firmware {firmware} (dialect {detected}) but dialect="
                f"{self.configured_dialect!r} was configured; set dialect=None to detect it, or flash the firmware"
            )
        with self.lock:
            self.dialect, self.firmware = detected, firmware
        powered = self.query_agreed("P2234", lambda tokens: wire.parse_value(tokens, (0, 1))) == 1
        with self.lock:
            self.power = powered
        if not powered:
            raise SetupRefused(f"{self.port}: the arm reports no external power; plug in its 12 V supply")
        # Drop moves a previous session may have left queued (a board that did not reset on open).
        if detected == "3.x":
            self.command("M2000")
        else:
            reply = self.channel.request("S1100", validate=no_payload)
            if reply.error_code != 20:  # firmware < 4.5 lacks S1100; its queue was reset by the boot
                self.raise_for_error(reply, "S1100")
        self.command("M2400 S0")  # suction mode 0: the tool offsets the reachability check assumes
        self.command("M17")  # attach all motors
        self.command("M2122 V1")  # `@9 V0` when motion ends
        self.command(wire.build_command("M2120", V=self.report_interval_s))  # `@3` position reports
        self.command(f"M2231 V{int(self.pump_wanted)}")
        decimals = wire.DECIMALS[detected]
        commanded = (
            np.array(self.query_agreed("P2220", lambda tokens: tuple(wire.parse_xyz(tokens, decimals))))
            if detected == "3.x"
            else None
        )
        pose = self.confirmed_pose(after=time.monotonic(), expect=commanded)  # where the arm is, honestly
        with self.lock:
            self.v3_commanded = commanded
            self.last_pose = pose
            self.needs_init = False
            self._init_started = False

    def state(self) -> str:
        """closed, disconnected, booting, initialising or ready (call with the lock held)."""
        if not self.channel.wanted_open:
            return "closed"
        if not self.channel.alive:
            return "disconnected"
        if self.booting:
            return "booting"
        return "initialising" if self.needs_init else "ready"

    def require_dialect(self) -> str:
        if self.dialect is None:
            raise ArmError(f"{self.port}: firmware dialect unknown; connect() has not completed")
        return self.dialect

    def _refuse_send_locked(self) -> str | None:
        if self.booting:  # a booting board discards its input: say so now instead of timing out
            return f"the board is rebooting ({self.channel.last_error}); it is re-initialised on the next call"
        return None

    # ================================================================== commands and agreed readings
    def command(self, command: str) -> None:
        self.raise_for_error(self.channel.request(command, validate=no_payload), command)

    def query(self, command: str, parse: Callable[[tuple[str, ...]], T], timeout_s: float | None = None) -> T:
        reply = self.channel.request(command, timeout_s, validate=parse)
        self.raise_for_error(reply, command)
        return parse(reply.payload)

    def raise_for_error(self, reply: wire.Reply, command: str) -> None:
        if reply.ok:
            return
        hint = {
            20: f"; firmware {self.firmware or '?'} lacks this command",
            24: "; plug in the arm's 12 V supply",
            27: "; the motors were detached, they are re-attached on the next call",
        }.get(reply.error_code or 0, "")
        if reply.error_code == 27:
            with self.lock:
                self.needs_init = True
        raise ArmError(f"{self.port}: firmware answered {reply.describe_error()} to '{command}'{hint}")

    def query_agreed(self, command: str, parse: Callable[[tuple[str, ...]], T]) -> T:
        """A value asked twice that came back the same twice: a changed digit passes the format check."""
        previous: list[T] = []
        for _ in range(_AGREEMENT_READS):
            value = self.query(command, parse)
            if previous and value == previous[-1]:
                return value
            if previous:
                with self.lock:
                    self.counters.disagreeing_readings += 1
            previous.append(value)
        raise ArmError(f"{self.port}: {_AGREEMENT_READS} answers to '{command}' in a row disagree: {previous}")

    def read_pose_once(self, after: float) -> np.ndarray:
        """One strictly parsed reading, not yet confirmed. 4.x P2220 reads the encoders; 3.x P2220 answers the
        commanded target, so 3.x takes the first `@3` report after `after`, or the joint angles (P2200)."""
        decimals = wire.DECIMALS[self.require_dialect()]
        if self.require_dialect() == "4.x":
            return self.query("P2220", lambda tokens: wire.parse_xyz(tokens, decimals))
        wait_s = 3.0 * self.report_interval_s + READ_POLL_S
        with self.events:
            fresh = self.events.wait_for(lambda: self.report is not None and self.report[0] > after, timeout=wait_s)
            if fresh:
                assert self.report is not None
                return self.report[1].copy()
            self.counters.report_fallbacks += 1
        return forward_kinematics(self.query("P2200", lambda tokens: wire.parse_angles(tokens, decimals)))

    def confirmed_pose(
        self, after: float, expect: np.ndarray | None = None, first: np.ndarray | None = None
    ) -> np.ndarray:
        """A pose two independent sources agree on: a reading within `pose_tolerance_mm` of `expect` (the
        target the arm reported reaching, or the last confirmed pose), or of the reading before it."""
        previous = first
        for _ in range(_AGREEMENT_READS):
            reading = self.read_pose_once(after)
            if (expect is not None and wire.poses_agree(reading, expect, self.pose_tolerance_mm)) or (
                previous is not None and wire.poses_agree(reading, previous, self.pose_tolerance_mm)
            ):
                with self.lock:
                    self.last_pose = reading.copy()
                return reading
            if previous is not None:
                with self.lock:
                    self.counters.disagreeing_readings += 1
            previous = reading
            with self.lock:
                after = self.report[0] if self.report is not None else time.monotonic()
        raise ArmError(
            f"{self.port}: {_AGREEMENT_READS} position readings in a row disagree by more than "
            f"pose_tolerance_mm={self.pose_tolerance_mm} (the arm is moving, or the line corrupts them); "
            "none was used"
        )

    # ================================================================== lines from the reader thread
    def _handle_line(self, text: str, repeated: bool) -> None:
        """Every line that is no reply: events, banners, firmware messages, noise."""
        if repeated and (wire.is_boot_line(text) or text.startswith(("@1", "@5"))):
            with self.lock:
                self.counters.duplicate_lines += 1  # a line sent twice is not a second reset or power event
            return
        event = wire.find_event(text)
        if event is not None:
            self._handle_event(event)
            return
        with self.lock:
            if wire.is_boot_line(text):
                if not self.booting:
                    self._board_reset_locked(text)
                    self.booting = True
                    self.ready.clear()
                elif not self._banner_seen:
                    self.counters.resets_on_open += 1  # the open itself reset the board (DTR)
                    self._boot_started_locked()
                self._banner_seen = True
            elif text.startswith("echo:Unknown command"):  # 3.x: the request never gets a `$n` reply
                self.counters.unknown_commands += 1
                self.channel.last_error = f"firmware: {text}"
            else:
                self.counters.junk_lines += 1

    def _handle_event(self, event: wire.Event) -> None:
        now = time.monotonic()
        try:
            value = self._parse_event(event)
        except wire.WireError:
            with self.lock:
                if event.code in (1, 3, 5, 6, 9):
                    self.counters.garbled_lines += 1
                else:
                    self.counters.junk_lines += 1
            return
        with self.lock:
            if event.code == 3 and isinstance(value, np.ndarray):
                previous = self.report
                if (
                    previous is not None
                    and event.text == self._report_text
                    and now - previous[0] < 0.5 * self.report_interval_s
                ):
                    self.counters.duplicate_lines += 1  # one report sent twice is not two readings
                    return
                self.report, self._report_text = (now, value), event.text
                self.events.notify_all()
            elif event.code == 9 and value == 0:
                self.stopped_at = now
                self.events.notify_all()
            elif event.code == 6:
                self.tip = value != 0
            elif event.code == 5 and value == 0:
                self.power = False
                self.counters.power_lost += 1
                self.channel.last_error = "external power lost (@5 V0)"
            elif event.code == 1 or (event.code == 5 and value == 1):
                self._ready_line_locked(event)
        if self.on_event is not None:
            try:
                self.on_event(event.text)
            except Exception as exc:  # the caller's handler must not kill the reader
                with self.lock:
                    self.channel.last_error = f"on_event handler failed: {type(exc).__name__}: {exc}"

    def _parse_event(self, event: wire.Event) -> np.ndarray | int | None:
        """The payload of the events acted on, parsed strictly (a cut `@3` is not a position)."""
        if event.code == 3:
            dialect = self.dialect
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
        power_was = self.power
        boots_power = False
        if power:
            self.power = True
            # The first power report after a boot belongs to that boot, whenever it comes: 3.x checks power once
            # a second and may answer (a probe, the whole set-up) before it reports; 4.x reports it after `@1`.
            boots_power = not self._boot_power_seen and time.monotonic() - self._boot_at <= self.boot_timeout_s
            self._boot_power_seen = True
        if self.booting:
            self.booting = False  # the ready line of the boot we are waiting for (3.x: `@5 V1`)
        elif self.needs_init and not self._init_started:
            pass  # a repeat of the ready line that the next call acts on
        elif power and power_was is False:
            self.counters.power_restored += 1  # power came back without a reset: motors need re-attaching
            self.needs_init = True
        elif power and (boots_power or self.dialect != "3.x"):
            # The boot's own report (late, after the set-up began), or 4.x reporting power after its ready line:
            # nothing changed, power never went away.
            self.counters.boot_power_reports += 1
            return
        else:
            # `@1`, or 3.x `@5 V1` while power was on, whose banner was lost: the board did reset.
            self._board_reset_locked(event.text)
            self._boot_power_seen = power  # this `@5 V1` was that boot's report
        self.ready.set()

    def _board_reset_locked(self, line: str) -> None:
        self.counters.board_resets += 1
        self._boot_started_locked()
        self.needs_init = True
        self._init_started = False
        self.v3_commanded = None
        self.report = None
        self.motion_unsettled = False  # the reset stopped the motion and emptied the queue
        self.channel.last_error = f"board reset detected ({line!r})"
        self.channel.fail_pending_locked(
            f"{self.port}: the board reset ({line!r}); it is re-initialised on the next call"
        )

    def _boot_started_locked(self) -> None:
        """A boot began now (the open's reset, a banner, a reset seen): its power report is still to come."""
        self._boot_at = time.monotonic()
        self._boot_power_seen = False
