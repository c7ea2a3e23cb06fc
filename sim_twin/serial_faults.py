"""Fault injection for the serial emulator: what a real USB serial line does to the bytes between a host and a
uArm (reference sections 1.1, 1.2 and 4), written from the line's failure modes, not from any client.

Board -> host, per line: lost, cut short (and the cut may take the line end with it, so the rest runs into the
next line), a digit changed into another digit (every format check still passes), bytes replaced by junk,
debug text in front, sent twice; and bursts: a run of consecutive lines lost together (a USB hiccup).
Host -> board, per request: lost BEFORE the board (never executed, never answered) versus executed with its
reply lost AFTER it. Every draw comes from one seeded generator, so a seed replays the same faults for the
same traffic.
"""

from __future__ import annotations

import argparse
import random
from dataclasses import dataclass, field, fields
from typing import Any

# Debug text that V4 builds with UART_DEBUG print in front of replies (reference 1.2).
_DEBUG_NOISE = (b"value:512      value2:498", b"\x00\xff", b"#@!")
_JUNK_BYTES = b"~^`|{}?*&%"
_DIGITS = b"0123456789"
GARBLE_KINDS = ("truncate", "digit", "noise", "bytes")
_RATES = ("drop_rate", "duplicate_rate", "garble_rate", "burst_rate", "command_loss_rate", "no_reply_rate")


def _option(default: Any, help: str, flag: str = "", **argparse_kwargs: Any) -> Any:
    """A FaultConfig field declared with its `sslrl twin-serial` flag (`flag`: "" for --name-with-dashes).
    sim_twin may not import sslrl_core, so this is the `setting()` pattern in the small: one declaration, the
    flags generated from it (`add_fault_flags`, `fault_config_from`)."""
    return field(default=default, metadata={"help": help, "flag": flag, "argparse": argparse_kwargs})


@dataclass(frozen=True)
class FaultConfig:
    """Rates are probabilities per line in [0, 1]; periods in seconds (None = never)."""

    drop_rate: float = _option(0.0, "probability an output line (reply or event) is lost on the way to the host")
    duplicate_rate: float = _option(0.0, "probability an output line arrives twice")
    garble_rate: float = _option(0.0, "probability an output line is corrupted, in one of --garble-kinds")
    garble_kinds: tuple[str, ...] = _option(GARBLE_KINDS, "how a garbled line is corrupted", nargs="+",
                                            choices=GARBLE_KINDS)
    burst_rate: float = _option(0.0, "probability an output line starts a burst: it and the next burst_lines - 1 "
                                     "are lost")
    burst_lines: int = _option(4, "lines lost in one burst")
    command_loss_rate: float = _option(0.0, "probability a command is lost before the board: not run, no reply")
    no_reply_rate: float = _option(0.0, "probability a command runs but its reply is lost after it")
    reset_every_s: float | None = _option(None, "board reset period in seconds (banner again, state cleared, pose "
                                                "kept)", flag="--reset-every")
    vanish_every_s: float | None = _option(None, "port vanishing period in seconds (the pty closes ...)",
                                           flag="--vanish-every")
    vanish_for_s: float = _option(1.0, "... and comes back as a new device after this many seconds",
                                  flag="--vanish-for")

    def __post_init__(self) -> None:
        for name in _RATES:
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {value}")
        unknown = set(self.garble_kinds) - set(GARBLE_KINDS)
        if unknown or not self.garble_kinds:
            raise ValueError(f"garble_kinds must be a non-empty subset of {GARBLE_KINDS}, got {self.garble_kinds}")
        if self.burst_lines < 1:
            raise ValueError(f"burst_lines must be >= 1, got {self.burst_lines}")
        for name in ("reset_every_s", "vanish_every_s"):
            value = getattr(self, name)
            if value is not None and value <= 0:
                raise ValueError(f"{name} must be > 0 seconds or None, got {value}")
        if self.vanish_for_s < 0:
            raise ValueError(f"vanish_for_s must be >= 0, got {self.vanish_for_s}")


def add_fault_flags(parser: argparse.ArgumentParser) -> None:
    """One flag per FaultConfig field, generated from its declaration."""
    for f in fields(FaultConfig):
        meta = f.metadata
        kwargs = dict(meta["argparse"])
        if "nargs" not in kwargs:
            kwargs["type"] = int if f.type in ("int", int) else float
        default = f" (default: {' '.join(f.default) if isinstance(f.default, tuple) else f.default})"
        parser.add_argument(meta["flag"] or "--" + f.name.replace("_", "-"), dest=f.name, default=f.default,
                            help=meta["help"] + default, **kwargs)


def fault_config_from(args: argparse.Namespace) -> FaultConfig:
    """The FaultConfig of parsed flags (ValueError naming the bad one)."""
    values = {f.name: getattr(args, f.name) for f in fields(FaultConfig)}
    values["garble_kinds"] = tuple(values["garble_kinds"])
    return FaultConfig(**values)


class FaultInjector:
    """Applies a FaultConfig to the lines crossing the emulated line, with its own seeded generator."""

    def __init__(self, config: FaultConfig, seed: int | None = None) -> None:
        self.config = config
        self._random = random.Random(seed)
        self._burst_left = 0
        self.counts = {
            "dropped": 0,
            "duplicated": 0,
            "garbled": 0,
            "truncated": 0,
            "digit_changed": 0,
            "noise": 0,
            "bytes_replaced": 0,
            "burst_lost": 0,
            "bursts": 0,
            "command_lost": 0,
            "reply_lost": 0,
        }

    def _happens(self, rate: float) -> bool:
        return rate > 0.0 and self._random.random() < rate

    def incoming(self, line: bytes) -> bool:
        """Whether a request line reaches the board (False: lost before it, so never executed)."""
        if self._happens(self.config.command_loss_rate):
            self.counts["command_lost"] += 1
            return False
        return True

    def outgoing(self, line: bytes, is_reply: bool) -> list[bytes]:
        """The bytes actually written for one outgoing line (possibly none, or twice)."""
        if self._burst_left > 0:
            self._burst_left -= 1
            self.counts["burst_lost"] += 1
            return []
        if self._happens(self.config.burst_rate):
            self._burst_left = self.config.burst_lines - 1
            self.counts["bursts"] += 1
            self.counts["burst_lost"] += 1
            return []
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
        kind = self._random.choice(self.config.garble_kinds)
        digits = [index for index, byte in enumerate(body) if byte in _DIGITS]
        if kind == "digit" and not digits:
            kind = "noise"
        if kind in ("truncate", "bytes") and len(body) < 2:
            kind = "noise"
        if kind == "truncate":
            self.counts["truncated"] += 1
            cut = body[: self._random.randrange(1, len(body))]
            # Half the time the line end goes too: the cut line runs into the next one.
            return cut + (ending if self._random.random() < 0.5 else b"")
        if kind == "digit":
            self.counts["digit_changed"] += 1
            corrupted = bytearray(body)
            index = self._random.choice(digits)
            corrupted[index] = self._random.choice([d for d in _DIGITS if d != corrupted[index]])
            return bytes(corrupted) + ending
        if kind == "noise":
            self.counts["noise"] += 1
            return self._random.choice(_DEBUG_NOISE) + body + ending
        self.counts["bytes_replaced"] += 1
        corrupted = bytearray(body)
        for _ in range(self._random.randint(1, 3)):
            corrupted[self._random.randrange(len(corrupted))] = self._random.choice(_JUNK_BYTES)
        return bytes(corrupted) + ending
