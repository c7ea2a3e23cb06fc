"""A uArm Swift Pro on a pseudo-terminal, backed by the twin's physics (`sslrl twin-serial`).

One thread owns the twin: it steps physics (in real time, or `time_scale` times faster, so that moves take less
wall time in benchmarks; the firmware's own timing, boot and reports stay in real time), reads
request lines from the pty master through the fault injector, lets `FirmwareEmulation` answer them and writes
replies and events through the fault injector. 4.x real-time characters (`?`, `!`, `~`, `@`, Ctrl-X) are taken
out of the byte stream before lines are assembled, as the firmware's UART interrupt does (reference 1.1).

Opening the port resets the board when it raises DTR (Arduino auto-reset): banner, input ignored during boot.
A pty has no modem lines, so DTR is modelled the way Linux drives it: the first open of a device raises it,
and a close drops it only when the port's HUPCL flag is set (the default; `stty -hupcl` clears it). A client
that clears HUPCL can therefore re-open the port without resetting the board, as on a real Arduino.
The "port vanishing" fault closes the master (the client's reads fail) and opens a new pty after a while,
re-pointing an optional symlink.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import os
import select
import signal
import sys
import termios
import threading
import time
import tty
from pathlib import Path

from sim_twin.arm import UArmTwin
from sim_twin.config import TwinConfig
from sim_twin.firmware import FirmwareEmulation, Output
from sim_twin.serial_faults import FaultConfig, FaultInjector, add_fault_flags, fault_config_from
from sim_twin.serial_protocol import DIALECTS

_POLL_S = 0.005
_MAX_PHYSICS_CATCH_UP_S = 0.1  # after a stall, do not burst-simulate more than this at once (simulated s)
REALTIME_CHARS = b"?!~@\x18"  # 4.x: status, feed hold, resume, safety door, soft reset


class UArmSerialEmulator:
    def __init__(
        self,
        twin: UArmTwin | None = None,
        dialect: str = "4.x",
        faults: FaultConfig | None = None,
        seed: int | None = None,
        boot_delay_s: float = 0.3,
        link: str | os.PathLike | None = None,
        twin_lock: threading.Lock | None = None,
        time_scale: float = 1.0,
    ) -> None:
        """``twin_lock``: held while this emulator steps or reads the twin, for a twin shared with a renderer
        in another thread (the ROS twin node in serial mode). ``time_scale``: simulated physics seconds per
        wall second; 1 is real time, more makes moves (only) faster for benchmarks."""
        if dialect not in DIALECTS:
            raise ValueError(f"dialect must be one of {sorted(DIALECTS)}, got {dialect!r}")
        if not time_scale > 0:
            raise ValueError(f"time_scale must be > 0, got {time_scale}")
        self.time_scale = float(time_scale)
        self.twin = twin or UArmTwin(TwinConfig(firmware=dialect, fast_render=True), seed=seed)
        self.dialect = dialect
        self.faults = FaultInjector(faults or FaultConfig(), seed)
        self.firmware = FirmwareEmulation(self.twin, dialect)
        self.boot_delay_s = boot_delay_s
        self.link = Path(link) if link is not None else None
        self._master: int | None = None
        self._device_path = ""
        self._connected = False
        self._rx = bytearray()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._twin_lock = twin_lock if twin_lock is not None else contextlib.nullcontext()
        self._requests: list[tuple[str, float]] = []  # (kind, argument) injected from other threads
        self._back_at: float | None = None
        self._sim_clock: float | None = None
        self._wall_origin = 0.0
        self._dtr_dropped = True  # a fresh device: its first open raises DTR
        self.on_new_device = None  # optional callable(path) after the port came back
        self.generation = 0  # counts pty (re)creations
        self.boots = 0  # board resets: DTR on open, injected resets, soft resets

    # ------------------------------------------------------------------ lifecycle
    @property
    def device_path(self) -> str:
        return self._device_path

    @property
    def connected(self) -> bool:
        return self._connected

    def start(self) -> UArmSerialEmulator:
        self._open_pty()
        self._thread = threading.Thread(target=self._run, name="uarm-serial-emulator", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
            self._thread = None
        self._close_pty()
        self._remove_link()

    def _remove_link(self) -> None:
        """Remove our symlink on every exit: left behind, it points at a pty number the next terminal reuses."""
        if self.link is None:
            return
        with contextlib.suppress(OSError):
            if self.link.is_symlink() and os.readlink(self.link) == self._device_path:
                self.link.unlink()

    def __enter__(self) -> UArmSerialEmulator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # ------------------------------------------------------------------ fault controls (thread-safe)
    def inject_board_reset(self) -> None:
        with self._lock:
            self._requests.append(("reset", 0.0))

    def inject_power(self, on: bool) -> None:
        """The arm's 12 V supply goes away (motors go limp, `@5 V0`) or comes back (`@5 V1`); no reset."""
        with self._lock:
            self._requests.append(("power", 1.0 if on else 0.0))

    def inject_port_vanish(self, down_s: float | None = None) -> None:
        with self._lock:
            self._requests.append(("vanish", self.faults.config.vanish_for_s if down_s is None else down_s))

    # ------------------------------------------------------------------ pty
    def _open_pty(self) -> None:
        master, slave = os.openpty()
        tty.setraw(slave)
        attributes = termios.tcgetattr(slave)
        attributes[2] |= termios.HUPCL  # a serial device's default: closing the port drops DTR
        termios.tcsetattr(slave, termios.TCSANOW, attributes)
        self._device_path = os.ttyname(slave)
        # Closing our slave end makes the master report HUP until a client opens the port.
        os.close(slave)
        os.set_blocking(master, False)
        self._master = master
        self._connected = False
        self._dtr_dropped = True
        self._rx.clear()
        self.generation += 1
        if self.link is not None:
            temporary = self.link.with_name(self.link.name + ".tmp")
            with contextlib.suppress(FileNotFoundError):
                temporary.unlink()
            temporary.symlink_to(self._device_path)
            os.replace(temporary, self.link)

    def _close_pty(self) -> None:
        if self._master is not None:
            with contextlib.suppress(OSError):
                os.close(self._master)
            self._master = None
        self._connected = False

    # ------------------------------------------------------------------ loop
    def sim_time(self, wall: float) -> float:
        """Simulated physics seconds at monotonic wall time `wall`."""
        return self._wall_origin + (wall - self._wall_origin) * self.time_scale

    def _run(self) -> None:
        now = time.monotonic()
        self._wall_origin = now
        self._sim_clock = now
        next_reset = now + self.faults.config.reset_every_s if self.faults.config.reset_every_s else None
        next_vanish = now + self.faults.config.vanish_every_s if self.faults.config.vanish_every_s else None
        while not self._stop.is_set():
            wall = now = time.monotonic()
            with self._twin_lock:
                self._advance_physics(self.sim_time(wall))
            with self._lock:
                requests, self._requests = self._requests, []
            for kind, argument in requests:
                self._apply(kind, argument, now, wall)
            if next_reset is not None and wall >= next_reset:
                self._apply("reset", 0.0, now, wall)
                next_reset = wall + float(self.faults.config.reset_every_s or 0.0)
            if next_vanish is not None and wall >= next_vanish and self._master is not None:
                self._apply("vanish", self.faults.config.vanish_for_s, now, wall)
                next_vanish = wall + float(self.faults.config.vanish_every_s or 0.0)
            if self._master is None:
                if self._back_at is not None and wall >= self._back_at:
                    self._back_at = None
                    self._open_pty()
                    if self.on_new_device is not None:
                        self.on_new_device(self._device_path)
                else:
                    self._stop.wait(_POLL_S)
                continue
            self._service_port(now)
            with self._twin_lock:
                self._write(self.firmware.tick(now))

    def _apply(self, kind: str, argument: float, now: float, wall: float) -> None:
        if kind == "reset":
            self._boot(now)
        elif kind == "power":
            with self._twin_lock:
                self._write(self.firmware.power(bool(argument)))
        elif kind == "vanish" and self._master is not None:
            self._close_pty()
            self._back_at = wall + argument

    def _boot(self, now: float) -> None:
        self.boots += 1
        self._write(self.firmware.boot(now, self.boot_delay_s))

    def _advance_physics(self, now: float) -> None:
        assert self._sim_clock is not None
        catch_up = _MAX_PHYSICS_CATCH_UP_S * self.time_scale
        lag = min(now - self._sim_clock, catch_up)
        steps = int(lag / self.twin.model.opt.timestep)
        if steps > 0:
            self.twin.step(steps)
        self._sim_clock = (
            now if now - self._sim_clock > catch_up else self._sim_clock + steps * self.twin.model.opt.timestep
        )

    def _service_port(self, now: float) -> None:
        assert self._master is not None
        poller = select.poll()
        poller.register(self._master, select.POLLIN | select.POLLHUP | select.POLLERR)
        events = poller.poll(_POLL_S * 1000)
        flags = events[0][1] if events else 0
        if flags & select.POLLHUP and not flags & select.POLLIN:
            if self._connected:
                self._connected = False
                self._dtr_dropped = self._hangup_on_close()
            self._stop.wait(_POLL_S)  # nobody has the port open; HUP would otherwise wake poll at once
            return
        if not self._connected:
            self._connected = True
            if self._dtr_dropped:  # opening the port raised DTR: the Arduino resets
                self._dtr_dropped = False
                self._boot(now)
        if flags & select.POLLIN:
            try:
                chunk = os.read(self._master, 4096)
            except OSError as error:
                if error.errno in (errno.EIO, errno.EAGAIN):
                    return
                raise
            with self._twin_lock:
                self._receive(chunk, now)
                self._handle_lines(now)

    def _hangup_on_close(self) -> bool:
        """Whether the client's close dropped DTR (HUPCL set on the port; pty termios are shared)."""
        assert self._master is not None
        try:
            return bool(termios.tcgetattr(self._master)[2] & termios.HUPCL)
        except termios.error:
            return True

    def _receive(self, chunk: bytes, now: float) -> None:
        if self.dialect != "4.x":
            self._rx.extend(chunk)
            return
        for byte in chunk:  # the 4.x UART interrupt executes these wherever they appear
            if byte in REALTIME_CHARS:
                if self.firmware.accepting_input(now):
                    if byte == 0x18:
                        self.boots += 1
                    self._write(self.firmware.realtime(bytes([byte]), now, self.boot_delay_s))
            else:
                self._rx.append(byte)

    def _handle_lines(self, now: float) -> None:
        while True:
            ends = [i for i in (self._rx.find(b"\n"), self._rx.find(b"\r")) if i >= 0]
            if not ends:
                return
            end = min(ends)
            raw = bytes(self._rx[:end])
            del self._rx[: end + 1]
            if raw.strip() and not self.faults.incoming(raw):
                continue  # lost on the way: the board never saw it
            self._write(self.firmware.receive_line(raw.decode("ascii", errors="replace"), now))

    def _write(self, outputs: list[Output]) -> None:
        if self._master is None or not self._connected:
            return
        for output in outputs:
            for data in self.faults.outgoing(output.data, output.is_reply):
                try:
                    os.write(self._master, data)
                except OSError as error:
                    if error.errno in (errno.EIO, errno.EAGAIN):
                        return
                    raise


def build_arg_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sslrl twin-serial", description="Serve a simulated uArm Swift Pro on a pseudo-terminal."
    )
    parser.add_argument(
        "--dialect", choices=sorted(DIALECTS), default="4.x", help="firmware family to emulate"
    )
    parser.add_argument("--seed", type=int, default=None, help="seed of the twin and of the fault injector")
    parser.add_argument("--link", default=None, help="stable symlink to the (changing) device path")
    parser.add_argument("--boot-delay", type=float, default=0.3, help="seconds of boot after a reset")
    add_fault_flags(parser)
    parser.add_argument("--time-scale", type=float, default=1.0, help="simulated seconds per wall second")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_arg_parser().parse_args(argv)
    try:
        faults = fault_config_from(args)
    except ValueError as error:
        print(f"twin-serial: {error}", file=sys.stderr)
        return 2
    stop = threading.Event()

    def on_signal(signum: int, frame: object) -> None:
        stop.set()

    signal.signal(signal.SIGHUP, on_signal)  # the terminal closed: stop and remove the link as well
    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    try:
        emulator = UArmSerialEmulator(
            dialect=args.dialect,
            faults=faults,
            seed=args.seed,
            boot_delay_s=args.boot_delay,
            link=args.link,
            time_scale=args.time_scale,
        )
    except ValueError as error:
        print(f"twin-serial: {error}", file=sys.stderr)
        return 2

    def announce(path: str) -> None:
        print(path, flush=True)

    emulator.on_new_device = announce
    try:
        emulator.start()
        announce(emulator.device_path)
        while not stop.wait(0.2):
            pass
    finally:
        emulator.stop()
        emulator.twin.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
