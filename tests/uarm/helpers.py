"""A `SerialArmBackend` wired to the serial emulator on a pseudo-terminal, plus small waiting helpers."""

from __future__ import annotations

import os
import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

from sim_twin import TwinConfig, UArmTwin  # noqa: E402
from sim_twin.serial_emulator import UArmSerialEmulator  # noqa: E402
from sim_twin.serial_faults import FaultConfig, FaultInjector  # noqa: E402
from sim_twin.serial_protocol import parse_seq  # noqa: E402
from uarm.serial_client import SerialArmBackend  # noqa: E402

DIALECTS = ("3.x", "4.x")
BOOT_DELAY_S = 0.05  # the emulated board's boot time after a reset (kept small: every connect pays it)
# Test timeouts: short enough that an expected timeout costs little, long enough for 2 shared CPU cores.
BACKEND_KWARGS: dict[str, object] = {
    "command_timeout_s": 0.4,
    "move_timeout_s": 6.0,
    "boot_timeout_s": 2.0,
    "reconnect_attempts": 8,
    "reconnect_backoff_s": 0.05,
}
_POLL_S = 0.005


def wait_until(predicate: Callable[[], bool], timeout_s: float = 3.0, what: str = "condition") -> None:
    """Wait for a condition (polling, never a fixed sleep); fail the test with `what` on timeout."""
    deadline = time.monotonic() + timeout_s
    pause = threading.Event()
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")
        pause.wait(_POLL_S)


@dataclass
class Rig:
    emulator: UArmSerialEmulator
    backend: SerialArmBackend
    received: list[str] = field(default_factory=list)  # request lines the emulated firmware was given

    @property
    def twin(self) -> UArmTwin:
        return self.emulator.twin

    def count(self, key: str) -> int:
        return int(self.backend.health()[key])

    def received_since(self, mark: int) -> list[str]:
        return list(self.received[mark:])

    def shutdown(self) -> None:
        self.backend.close()
        self.emulator.stop()
        self.twin.close()


def start_rig(
    emulated: str,
    *,
    faults: FaultConfig | None = None,
    link: Path | None = None,
    cube_xy_mm: tuple[float, float] | None = None,
    boot_delay_s: float = BOOT_DELAY_S,
    connect: bool = True,
    time_scale: float = 1.0,
    scripted: ScriptedFaults | None = None,
    seed: int = 0,
    **backend_kwargs: object,
) -> Rig:
    """An emulated `emulated`-dialect arm and a backend on its port; `backend_kwargs` override BACKEND_KWARGS."""
    twin = UArmTwin(TwinConfig(firmware=emulated, fast_render=True), seed=0)
    if cube_xy_mm is not None:
        twin.place_cube(*cube_xy_mm)  # before the emulator thread starts stepping the physics
    emulator = UArmSerialEmulator(
        twin=twin,
        dialect=emulated,
        faults=faults,
        seed=seed,
        boot_delay_s=boot_delay_s,
        link=link,
        time_scale=time_scale,
    )
    if scripted is not None:
        emulator.faults = scripted
    received: list[str] = []
    answer = emulator.firmware.receive_line

    def spy(line: str, now: float):  # every request line that reached the firmware, as bytes decoded
        received.append(line)
        return answer(line, now)

    emulator.firmware.receive_line = spy
    emulator.start()
    kwargs = {**BACKEND_KWARGS, **backend_kwargs}
    backend = SerialArmBackend(str(link) if link is not None else emulator.device_path, **kwargs)
    rig = Rig(emulator, backend, received)
    if connect:
        try:
            backend.connect()
        except BaseException:
            rig.shutdown()
            raise
    return rig


class JunkInjector:
    """Stands in for the emulator's FaultInjector: debug text in front of every reply (V4 UART_DEBUG builds)
    and a junk line plus a stray `#@!` before every event, deterministically."""

    def __init__(self) -> None:
        self.config = FaultConfig()
        self.counts = {"junk": 0}

    def incoming(self, line: bytes) -> bool:
        return True  # requests all reach the board

    def outgoing(self, line: bytes, is_reply: bool) -> list[bytes]:
        self.counts["junk"] += 1
        if is_reply:
            return [b"value:512      value2:498" + line]
        return [b"\x00\xff echo: busy\r\n", b"#@!" + line]


_REPLY_SEQ = re.compile(rb"^\$(\d+) ")


class ScriptedFaults(FaultInjector):
    """The emulator's injector (random faults from `config`) plus exact, scripted ones, for tests that need
    one particular fault: lose the next requests containing a text before the board (never executed), lose
    or rewrite the replies to them after it (executed), drop the next events starting with a text."""

    def __init__(self, config: FaultConfig | None = None, seed: int = 0) -> None:
        super().__init__(config or FaultConfig(), seed)
        self.lose_before: dict[str, int] = {}
        self.lose_reply: dict[str, int] = {}
        self.rewrite_reply: dict[str, list[Callable[[bytes], bytes]]] = {}
        self.drop_events: dict[str, int] = {}
        self._actions: dict[int, Callable[[bytes], bytes] | None] = {}
        self._lock = threading.Lock()

    @staticmethod
    def _take(table: dict[str, int], text: str) -> bool:
        for pattern, left in table.items():
            if left > 0 and pattern in text:
                table[pattern] = left - 1
                return True
        return False

    def incoming(self, line: bytes) -> bool:
        text = line.decode("ascii", errors="replace")
        with self._lock:
            if self._take(self.lose_before, text):
                self.counts["command_lost"] += 1
                return False
            seq = parse_seq(text)
            if seq is not None and self._take(self.lose_reply, text):
                self._actions[seq] = None
                return super().incoming(line)
            for pattern, rewrites in self.rewrite_reply.items():
                if seq is not None and rewrites and pattern in text:
                    self._actions[seq] = rewrites.pop(0)
                    break
        return super().incoming(line)

    def outgoing(self, line: bytes, is_reply: bool) -> list[bytes]:
        with self._lock:
            match = _REPLY_SEQ.match(line) if is_reply else None
            if match is not None and int(match.group(1)) in self._actions:
                action = self._actions.pop(int(match.group(1)))
                if action is None:
                    self.counts["reply_lost"] += 1
                    return []
                self.counts["garbled"] += 1
                return [action(line)]
            if not is_reply and self._take(self.drop_events, line.decode("ascii", errors="replace")):
                self.counts["dropped"] += 1
                return []
        return super().outgoing(line, is_reply)


def cut_to(keep: str) -> Callable[[bytes], bytes]:
    """A reply rewrite that cuts the line right after the text `keep` (keeping the line end)."""

    def rewrite(line: bytes) -> bytes:
        body = line.rstrip(b"\r\n")
        index = body.find(keep.encode())
        return line if index < 0 else body[: index + len(keep)] + line[len(body) :]

    return rewrite


def replace_text(old: str, new: str) -> Callable[[bytes], bytes]:
    """A reply rewrite that changes the first `old` into `new` (a changed digit keeps every format check)."""

    def rewrite(line: bytes) -> bytes:
        return line.replace(old.encode(), new.encode(), 1)

    return rewrite
