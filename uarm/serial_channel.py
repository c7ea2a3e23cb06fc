"""The uArm serial line's request/reply channel: one open port, its reader thread and the pending requests.

A request is one idempotent command sent under a fresh `#n` id; unanswered, it is asked again under a new id every
`retry_interval_s` until its budget ends, and the first reply to any of its ids that parses (and validates) answers
it; a corrupted one is asked again at once. A reply to an id no longer waited for is late or duplicated and never
answers another request. Every other line (events, banners, noise) goes to `on_line`, the board session's.

`lock` guards everything the reader thread touches, the session's state included: one lock for the line, so that a
reset the reader sees and a request being registered are ordered. `stop_generation` and its gate order the write of
a move against `stop()`: a move sent after a stop was called is never written.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import serial

try:
    import termios
except ImportError:  # Windows
    termios = None

from uarm import wire
from uarm.backend import ArmError, MoveInterrupted
from uarm.port_holders import port_holders

READ_POLL_S = 0.05  # reader wake-up period: how quickly it notices close()
_GARBLE_LIMIT = 6  # corrupted replies to one command before giving up on the line
_MAX_LINE_BYTES = 1024  # a "line" longer than any reply is noise without a terminator
_RECENT_IDS = 64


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


class SetupRefused(ArmError):
    """Connecting cannot succeed by asking again (port held by another program, wrong dialect, no power)."""


@dataclass
class Pending:
    """One command, sent under one or more ids (re-asks); the first parseable reply to any of them answers it."""

    command: str
    seqs: list[int] = field(default_factory=list)
    texts: deque[str] = field(default_factory=deque)
    arrived: threading.Event = field(default_factory=threading.Event)
    error: ArmError | None = None
    garbled: int = 0  # corrupted replies received for it


class Link:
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


def no_payload(tokens: tuple[str, ...]) -> None:
    """A move or setting is answered with a bare `ok`: a payload means another reply whose id was corrupted."""
    if tokens:
        raise wire.WireError(f"expected a bare `ok`, got payload {' '.join(tokens)!r}")


class SerialChannel:
    """Requests and replies over one port. `on_line(text, repeated)` gets every line that is no reply, from the
    reader thread; `refuse_send()`, called with `lock` held, says why a request may not be sent now (or None)."""

    def __init__(
        self,
        port: str,
        baudrate: int,
        *,
        command_timeout_s: float,
        retry_interval_s: float,
        on_line: Callable[[str, bool], None],
        refuse_send: Callable[[], str | None],
    ) -> None:
        self.port = port
        self.baudrate = baudrate
        self.command_timeout_s = command_timeout_s
        self.retry_interval_s = retry_interval_s
        self.lock = threading.Lock()  # state shared with the reader thread
        self.counters = SerialCounters()
        self.last_error = ""
        self.link: Link | None = None
        self.wanted_open = False  # connect() was called and close() was not
        self.fault_to_report: str | None = None  # a link fault no caller was told of yet
        self.recent_lines: deque[str] = deque(maxlen=8)
        self.stop_generation = 0
        self._gate = threading.Lock()  # orders "write a move" against "stop() was called"
        self._write_lock = threading.Lock()
        self._pending: dict[int, Pending] = {}
        self._seq = wire.SequenceCounter()
        self._answered: deque[int] = deque(maxlen=_RECENT_IDS)
        self._previous_line = ""
        self._on_line = on_line
        self._refuse_send = refuse_send

    @property
    def alive(self) -> bool:
        link = self.link
        return link is not None and link.alive

    def count_stop(self) -> None:
        """stop() was called: a move not written yet is not written any more."""
        with self._gate:
            self.stop_generation += 1

    # ------------------------------------------------------------------ the port
    def forget_lines_locked(self) -> None:
        """A new port is about to open: lines seen on the last one say nothing about it."""
        self.recent_lines.clear()
        self._previous_line = ""

    def open_port(self) -> None:
        """Open the port without a DTR pulse where the platform allows, and start its reader thread."""
        port = serial.Serial()
        port.port, port.baudrate, port.timeout, port.exclusive = self.port, self.baudrate, READ_POLL_S, True
        if os.name == "nt":
            port.dtr = port.rts = False  # Windows opens with the lines as set: no auto-reset pulse at all
        try:
            port.open()
        except (serial.SerialException, OSError, ValueError) as exc:
            if "exclusively lock" in str(exc):  # pyserial's flock: another program has the port open
                holders = port_holders(self.port)
                raise SetupRefused(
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
        link = Link(port)
        self.link = link
        link.reader = threading.Thread(target=self._read_loop, args=(link,), name="uarm-serial-reader", daemon=True)
        link.reader.start()

    def shutdown(self, link: Link | None, reason: str) -> None:
        """Close `link` and fail the requests waiting on it (with `reason`)."""
        if link is None:
            return
        link.closing = True
        with contextlib.suppress(Exception):
            link.serial.cancel_read()
        if link.reader is not None and link.reader is not threading.current_thread():
            link.reader.join(timeout=1.0)
        with contextlib.suppress(Exception):
            link.serial.close()
        with self.lock:
            if link.alive:
                link.reason = reason
                link.dead.set()
            if self.link is link:
                self.fail_pending_locked(f"{self.port}: {reason}")

    def _link_failed(self, link: Link, reason: str) -> None:
        message = (
            f"{self.port}: serial link lost ({reason}); the port is re-opened on the next call. "
            f"Check the USB cable and that no other program opened {self.port}"
        )
        with self.lock:
            if not link.alive:
                return
            link.reason = reason
            link.dead.set()
            self.counters.link_faults += 1
            self.last_error = message
            told_someone = self.fail_pending_locked(message)
            self.fault_to_report = None if told_someone else message
        self.shutdown(link, reason)

    def fail_pending_locked(self, message: str) -> bool:
        """Fail every waiting request with `message`; True if there was one."""
        waiting = {id(pending): pending for pending in self._pending.values()}.values()
        self._pending.clear()
        for pending in waiting:
            ids = ", ".join(f"#{seq}" for seq in pending.seqs)
            pending.error = ArmError(f"{message} (while waiting for the reply to '{ids} {pending.command}')")
            pending.arrived.set()
        return bool(waiting)

    # ------------------------------------------------------------------ requests
    def request(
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
        pending = Pending(command)
        try:
            self.transmit(pending, gate_generation, while_booting)
            next_send = time.monotonic() + self.retry_interval_s
            while True:
                now = time.monotonic()
                if now >= deadline:
                    break
                until = min(deadline, next_send) if resend else deadline
                if pending.arrived.wait(max(0.0, until - now)):
                    reply = self.take(pending, validate)
                    if reply is not None:
                        return reply
                    next_send = time.monotonic()  # corrupted: ask again now
                if resend and next_send <= time.monotonic() < deadline:
                    with self.lock:
                        self.counters.retries += 1
                    self.transmit(pending, gate_generation, while_booting)
                    next_send = time.monotonic() + self.retry_interval_s
        finally:
            self.finish(pending)
        with self.lock:
            self.counters.timeouts += 1
            ids = ", ".join(f"#{seq}" for seq in pending.seqs)
            message = (
                f"{self.port}: no reply to '{ids} {command}' within {budget:.2f} s (asked {len(pending.seqs)} "
                "time(s): the replies were lost, or the board is busy or rebooting); the link stays open"
            )
            self.last_error = message
        raise ArmError(message)

    def transmit(self, pending: Pending, gate_generation: int | None = None, while_booting: bool = False) -> None:
        """Send `pending`'s command (again) under a fresh id; with `gate_generation`, only if no stop() came since."""
        command = pending.command
        link = self.link
        if link is None or not link.alive:
            with self.lock:
                self.fault_to_report = None
            if link is None or not self.wanted_open:
                raise ArmError(f"{self.port}: not connected ({link.reason if link else 'port not open'})")
            raise ArmError(f"{self.port}: serial link lost ({link.reason}); the port is re-opened on the next call")
        wire.format_request(0, command)  # validates the characters before an id is taken
        with self.lock:
            if pending.error is not None:
                raise pending.error
            refusal = None if while_booting else self._refuse_send()
            if refusal is not None:
                raise ArmError(f"{self.port}: '{command}' not sent, {refusal}")
            seq = self._seq.next(self._pending)
            pending.seqs.append(seq)
            self._pending[seq] = pending
        data = wire.format_request(seq, command)
        try:
            if gate_generation is None:
                self._write(link, data)
            else:
                with self._gate:
                    if self.stop_generation != gate_generation:
                        raise MoveInterrupted(f"{self.port}: '{command}' not sent: stop() was called")
                    self._write(link, data)
        except (serial.SerialException, OSError) as exc:
            self._link_failed(link, f"write failed: {exc}")
            with self.lock:
                self.fault_to_report = None  # this caller is told now
            raise ArmError(f"{self.port}: serial link lost while sending '{command}' ({exc})") from exc

    def _write(self, link: Link, data: bytes) -> None:
        with self._write_lock:
            link.serial.write(data)

    def finish(self, pending: Pending) -> None:
        """Forget `pending`'s ids: replies that still come for them are late, never an answer to another."""
        with self.lock:
            for seq in pending.seqs:
                if self._pending.get(seq) is pending:
                    del self._pending[seq]

    def take(self, pending: Pending, validate: Callable[[tuple[str, ...]], object] | None = None) -> wire.Reply | None:
        """The first reply received for `pending` that parses (and validates); None if all were corrupted."""
        with self.lock:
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
                with self.lock:
                    self.counters.garbled_lines += 1
                    self.last_error = f"corrupted reply to '{pending.command}' (not used, asked again): {exc}"
                    garbled = self.counters.garbled_lines
                    pending.garbled += 1
                if pending.garbled >= _GARBLE_LIMIT:
                    raise ArmError(
                        f"{self.port}: {pending.garbled} corrupted replies to '{pending.command}' (last: {exc}; "
                        f"{garbled} on this link); check the cable, its shielding and the baud rate "
                        f"({self.baudrate})"
                    ) from exc
        return None

    # ------------------------------------------------------------------ reader thread
    def _read_loop(self, link: Link) -> None:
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
                    with self.lock:
                        self.counters.reader_errors += 1
                        self.last_error = f"reader error on line {line!r}: {type(exc).__name__}: {exc}"
            if len(buffer) > _MAX_LINE_BYTES:
                buffer.clear()
                with self.lock:
                    self.counters.junk_lines += 1

    def _handle_line(self, line: str) -> None:
        text = line.strip()
        if not text:
            return
        with self.lock:
            self.recent_lines.append(text)
            repeated, self._previous_line = text == self._previous_line, text
        found = wire.find_replies(text)
        if not found:
            self._on_line(text, repeated)
            return
        with self.lock:
            for seq, body in found:
                pending = self._pending.pop(seq, None)
                if pending is None:
                    # A repeated line, or a reply that came after its request was answered or gave up.
                    if seq in self._answered:
                        self.counters.duplicate_replies += 1
                    else:
                        self.counters.late_replies += 1
                    continue
                self._answered.append(seq)
                pending.texts.append(body)
                pending.arrived.set()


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
