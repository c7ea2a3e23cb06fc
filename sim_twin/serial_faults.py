"""Fault injection for the serial emulator: what real uArm links do to a host (reference, section 4)."""

from __future__ import annotations

import random
from dataclasses import dataclass

# Debug text that V4 builds with UART_DEBUG print in front of replies (reference 1.2).
_DEBUG_NOISE = (b"value:512      value2:498", b"\x00\xff", b"#@!")


@dataclass(frozen=True)
class FaultConfig:
    """Rates are per line, in [0, 1]; periods in seconds (None = never)."""

    drop_rate: float = 0.0  # any outgoing line (reply or event) is lost
    duplicate_rate: float = 0.0  # an outgoing line is sent twice
    garble_rate: float = 0.0  # an outgoing line gets corrupted bytes or debug noise in front
    no_reply_rate: float = 0.0  # a request is executed but its reply never comes
    reset_every_s: float | None = None  # the board resets (banner again, state cleared, pose kept)
    vanish_every_s: float | None = None  # the port disappears (pty closed) ...
    vanish_for_s: float = 1.0  # ... and comes back as a new device after this long

    def __post_init__(self) -> None:
        for name in ("drop_rate", "duplicate_rate", "garble_rate", "no_reply_rate"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")
        for name in ("reset_every_s", "vanish_every_s"):
            value = getattr(self, name)
            if value is not None and value <= 0:
                raise ValueError(f"{name} must be > 0 seconds or None, got {value}")
        if self.vanish_for_s < 0:
            raise ValueError(f"vanish_for_s must be >= 0, got {self.vanish_for_s}")


class FaultInjector:
    """Applies a FaultConfig to outgoing lines with its own seeded generator."""

    def __init__(self, config: FaultConfig, seed: int | None = None) -> None:
        self.config = config
        self._random = random.Random(seed)
        self.counts = {"dropped": 0, "duplicated": 0, "garbled": 0, "reply_lost": 0}

    def _happens(self, rate: float) -> bool:
        return rate > 0.0 and self._random.random() < rate

    def outgoing(self, line: bytes, is_reply: bool) -> list[bytes]:
        """The bytes actually written for one outgoing line (possibly none, or twice)."""
        if is_reply and self._happens(self.config.no_reply_rate):
            self.counts["reply_lost"] += 1
            return []
        if self._happens(self.config.drop_rate):
            self.counts["dropped"] += 1
            return []
        if self._happens(self.config.garble_rate):
            self.counts["garbled"] += 1
            line = self._garble(line)
        if self._happens(self.config.duplicate_rate):
            self.counts["duplicated"] += 1
            return [line, line]
        return [line]

    def _garble(self, line: bytes) -> bytes:
        body = line.rstrip(b"\r\n")
        ending = line[len(body) :]
        if self._random.random() < 0.5 or not body:
            return self._random.choice(_DEBUG_NOISE) + body + ending
        corrupted = bytearray(body)
        for _ in range(self._random.randint(1, 3)):
            index = self._random.randrange(len(corrupted))
            corrupted[index] = self._random.choice(b"~^`|{}?*&%")
        return bytes(corrupted) + ending
