"""Host side of the uArm Swift Pro serial wire format (firmware 3.x and 4.x): pure formatting and parsing.

Requests are ``#<n> <CMD> <fields>\\n``; replies ``$<n> ok[ payload]`` or ``$<n> E<code>`` (V3 answers an
unreachable move ``$<n> ok E22 unreachable``); events start with ``@<code>``. Real boards print debug text
and boot banners on the same line discipline, so replies and events are searched for anywhere in a line
(reference ``uarm_and_real_robot_rl.md`` 1.2, section 4). No I/O here.

What is found is parsed strictly: every field present, in order, each number in its dialect's exact format
(``DECIMALS``: 2 on 3.x, 4 on 4.x). A line cut short on the wire therefore never reads as a number
(``Z41`` of ``Z41.8600``); it is a `WireError` and the caller asks again. A digit changed into another passes
every format check, so values that matter are also checked for plausibility (`poses_agree`).
"""

from __future__ import annotations

import math
import re
from collections.abc import Container
from dataclasses import dataclass

import numpy as np

MAX_SEQ = 9999  # the SDK counts 1..9999 and wraps to 1
WIRE_DECIMALS = 2  # both dialects parse fixed-point; 0.01 mm is below the arm's repeatability
# V4 intercepts these anywhere in the byte stream (status, feed hold, resume, soft reset, safety door).
_REALTIME_CHARS = frozenset("?!~@\x18")

ERROR_MEANINGS = {
    20: "command does not exist",
    21: "parameter error",
    22: "position out of range (unreachable)",
    23: "command buffer full",
    24: "external power not connected",
    25: "operation failed",
    26: "encoder communication failed / routine unavailable",
    27: "motors disabled",
}

_REPLY = re.compile(r"\$(\d+) ")  # anywhere in the line: junk before replies is tolerated
_EVENT = re.compile(r"@(\d+)(?=\s|$)(.*)$")
_ERROR_TOKEN = re.compile(r"^E(\d\d)$")  # the firmware's codes are E20..E27: a cut `E2` is not one
_VALUE = re.compile(r"^V(\d+)$")
_VERSION = re.compile(r"^V(\d+)\.(\d+)\.(\d+)$")
# Digits after the point in the numbers each dialect prints (reference 1.0: `X200.00` / `X200.0000`).
DECIMALS = {"3.x": 2, "4.x": 4}
# Lines a board prints while it boots (V3 Marlin first lines; V4 banner before `@1`).
_V3_BOOT = ("start", "echo: External Reset", "echo:Marlin", "echo: Free Memory")
_V4_BOOT = ("device name :", "soft ver :", "api ver :", "work mode :")


class WireError(ValueError):
    """A line that claims to be a reply or event but cannot be parsed (corrupted on the wire)."""


def format_number(value: float, decimals: int = WIRE_DECIMALS) -> str:
    """Fixed-point, never exponent notation (V4 parses with ``%[0-9-+.]``), and no negative zero."""
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"cannot send non-finite number {value!r} to the arm")
    text = f"{number:.{decimals}f}"
    return text[1:] if text.startswith("-") and float(text) == 0.0 else text


def wire_value(value: float, decimals: int = WIRE_DECIMALS) -> float:
    """The number the firmware will parse from ``format_number(value)`` (check what is actually sent)."""
    return float(format_number(value, decimals))


def build_command(code: str, **fields: float) -> str:
    """``build_command("G0", X=200, Y=0, Z=150, F=6000)`` -> ``"G0 X200.00 Y0.00 Z150.00 F6000.00"``.
    Field order is kept (V4 ``G2204`` insists on X, Y, Z, F)."""
    parts = [code] + [f"{letter}{format_number(value)}" for letter, value in fields.items()]
    return " ".join(parts)


def format_request(seq: int, command: str) -> bytes:
    """One request line. Refuses characters that V4 would execute as real-time commands."""
    bad = _REALTIME_CHARS.intersection(command) | {c for c in command if c in "\r\n"}
    if bad:
        raise ValueError(f"command {command!r} contains characters the firmware intercepts: {sorted(bad)}")
    return f"#{seq} {command}\n".encode("ascii")


class SequenceCounter:
    """Request ids 1..limit, wrapping to 1, skipping ids still awaiting a reply."""

    def __init__(self, limit: int = MAX_SEQ) -> None:
        if limit < 2:
            raise ValueError(f"sequence limit must be >= 2, got {limit}")
        self.limit = limit
        self._last = 0

    def next(self, in_use: Container[int] = ()) -> int:
        for _ in range(self.limit):
            self._last = self._last % self.limit + 1
            if self._last not in in_use:
                return self._last
        raise RuntimeError(f"all {self.limit} request ids are awaiting replies")


@dataclass(frozen=True)
class Reply:
    seq: int
    error_code: int | None  # None for a plain `ok`
    payload: tuple[str, ...]  # tokens after `ok` (empty for errors)
    text: str  # the reply as received, from `$<n>` on

    @property
    def ok(self) -> bool:
        return self.error_code is None

    def describe_error(self) -> str:
        meaning = ERROR_MEANINGS.get(self.error_code or 0, "unknown error code")
        return f"E{self.error_code} ({meaning})"


@dataclass(frozen=True)
class Event:
    code: int
    tokens: tuple[str, ...]
    text: str


def find_reply(line: str) -> tuple[int, str] | None:
    """(id, text from `$<n>` on) of the first reply in the line, wherever it starts."""
    found = find_replies(line)
    return found[0] if found else None


def find_replies(line: str) -> list[tuple[int, str]]:
    """Every reply in a line. A reply whose tail (and line end) was lost runs into the next one:
    ``$4 ok X185.96$5 ok V1`` holds a cut reply to 4 (rejected by its parser) and a whole reply to 5."""
    starts = list(_REPLY.finditer(line))
    found = []
    for index, match in enumerate(starts):
        end = starts[index + 1].start() if index + 1 < len(starts) else len(line)
        found.append((int(match.group(1)), line[match.start() : end].strip()))
    return found


def parse_reply(seq: int, text: str) -> Reply:
    """Parse the text returned by `find_reply`; raise WireError unless it is exactly one of the reply forms:
    ``ok[ payload]``, ``E<code>`` (4.x), ``ok E<code> unreachable`` (3.x refusing a move)."""
    tokens = text.split()[1:]
    if not tokens:
        raise WireError(f"reply {text!r} has no status")
    status = tokens[0].upper()  # firmware 2.x/early 3.x print `OK`
    if status == "OK":
        rest = tuple(tokens[1:])
        if rest and rest[0][:1] == "E" and rest[0][1:2].isdigit():
            error = _ERROR_TOKEN.match(rest[0])
            if error is None or rest[1:] != ("unreachable",):
                raise WireError(f"reply {text!r} is not `ok E<code> unreachable`")
            return Reply(seq, int(error.group(1)), (), text)  # V3: deliberately "ok" for an unreachable move
        return Reply(seq, None, rest, text)
    error = _ERROR_TOKEN.match(status)
    if error and len(tokens) == 1:
        return Reply(seq, int(error.group(1)), (), text)
    raise WireError(f"reply {text!r} is neither `ok` nor `E<code>`")


def find_event(line: str) -> Event | None:
    """The `@<code>` event in a line (its payload is parsed by the caller, strictly)."""
    match = _EVENT.search(line)
    if match is None:
        return None
    return Event(int(match.group(1)), tuple(match.group(2).split()), line[match.start() :].strip())


def parse_fields(tokens: tuple[str, ...] | list[str], letters: str, decimals: int) -> dict[str, float]:
    """Exactly the fields `letters`, in that order, each a fixed-point number with exactly `decimals` digits
    after the point, as the firmware prints them: ``("X200.00", "Y0.00", "Z150.00"), "XYZ", 2``.

    A reply cut short on the wire (``Z41`` for ``Z41.8600``) or with a field missing is a WireError, never a
    number: the caller asks again."""
    number = _number_pattern(decimals)
    joined = " ".join(tokens)
    if len(tokens) != len(letters):
        raise WireError(f"expected fields {' '.join(letters)}, got {joined!r}")
    fields: dict[str, float] = {}
    for letter, token in zip(letters, tokens, strict=True):
        if token[:1] != letter or not number.fullmatch(token[1:]):
            expected = f"{letter}<number with {decimals} decimals>"
            raise WireError(f"malformed field {token!r} in {joined!r} (expected {expected})")
        fields[letter] = float(token[1:])
    return fields


def _number_pattern(decimals: int) -> re.Pattern[str]:
    if decimals not in _NUMBER_PATTERNS:
        _NUMBER_PATTERNS[decimals] = re.compile(rf"-?\d+\.\d{{{decimals}}}" if decimals else r"-?\d+")
    return _NUMBER_PATTERNS[decimals]


_NUMBER_PATTERNS: dict[int, re.Pattern[str]] = {}


def parse_xyz(tokens: tuple[str, ...] | list[str], decimals: int) -> np.ndarray:
    """``P2220`` payload ``X.. Y.. Z..`` -> (x, y, z) mm."""
    fields = parse_fields(tokens, "XYZ", decimals)
    return np.array([fields["X"], fields["Y"], fields["Z"]])


def parse_report(tokens: tuple[str, ...] | list[str], decimals: int) -> np.ndarray:
    """``@3`` position report ``X.. Y.. Z.. R..`` (R the wrist angle) -> (x, y, z) mm."""
    fields = parse_fields(tokens, "XYZR", decimals)
    return np.array([fields["X"], fields["Y"], fields["Z"]])


def parse_angles(tokens: tuple[str, ...] | list[str], decimals: int) -> np.ndarray:
    """``P2200`` payload ``B.. L.. R..`` -> firmware angles (B, L, R) in degrees."""
    fields = parse_fields(tokens, "BLR", decimals)
    return np.array([fields["B"], fields["L"], fields["R"]])


def parse_value(tokens: tuple[str, ...] | list[str], allowed: Container[int] | None = None) -> int:
    """The integer of a ``V<n>`` payload (pump status, is-moving, power)."""
    match = _VALUE.match(tokens[0]) if len(tokens) == 1 else None
    if match is None:
        raise WireError(f"expected V<integer>, got {' '.join(tokens)!r}")
    value = int(match.group(1))
    if allowed is not None and value not in allowed:
        raise WireError(f"value V{value} outside the expected set")
    return value


def poses_agree(first: np.ndarray, second: np.ndarray, tolerance_mm: float) -> bool:
    """Plausibility of a measured pose: two independent sources (two readings, or a reading and the pose the
    arm was commanded to and said it reached) within `tolerance_mm`. A digit changed on the wire passes
    every format check; it cannot also match an independent source."""
    return bool(np.linalg.norm(np.asarray(first, float) - np.asarray(second, float)) <= tolerance_mm)


def parse_version(tokens: tuple[str, ...] | list[str]) -> tuple[int, int, int]:
    """``("V4.10.0",)`` -> ``(4, 10, 0)``."""
    match = _VERSION.match(tokens[0]) if len(tokens) == 1 else None
    if match is None:
        raise WireError(f"firmware version {' '.join(tokens)!r} is not V<major>.<minor>.<patch>")
    major, minor, patch = (int(group) for group in match.groups())
    return major, minor, patch


def dialect_of_version(version: tuple[int, int, int]) -> str:
    """Firmware family from ``P2203``: 3.x is Marlin-based, 4.x grbl-based."""
    major = version[0]
    if major == 3:
        return "3.x"
    if major >= 4:
        return "4.x"
    raise ValueError(f"firmware V{'.'.join(map(str, version))} speaks the old 2.x protocol; flash firmware 3.x or 4.x")


def is_boot_line(line: str) -> bool:
    """A banner line a board prints when it resets (not the ready line itself)."""
    text = line.strip()
    return text == _V3_BOOT[0] or any(text.startswith(prefix) for prefix in (*_V3_BOOT[1:], *_V4_BOOT))
