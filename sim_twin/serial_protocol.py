"""Wire format of the uArm Swift Pro serial protocol in its two firmware dialects (3.x Marlin, 4.x grbl):
parsing requests and formatting replies, events and banners. No I/O and no physics here."""

from __future__ import annotations

import re
from dataclasses import dataclass, field


@dataclass(frozen=True)
class Dialect:
    name: str
    firmware_version: str
    api_version: str
    device_name_payload: str
    hardware_version: str
    decimals: int
    terminator: str  # after replies with a payload and after events
    plain_ok_terminator: str  # after an `ok` without payload
    boot_lines: tuple[str, ...]  # printed when the board resets
    ready_lines: tuple[str, ...]  # printed when the board is ready (end of boot)


DIALECTS: dict[str, Dialect] = {
    "3.x": Dialect(
        name="3.x",
        firmware_version="V3.2.0",
        api_version="V3.2.0",
        device_name_payload="VSwiftPro",
        hardware_version="V3.3.1",
        decimals=2,
        terminator="\r\n",
        plain_ok_terminator="\n",
        boot_lines=(
            "start",
            "echo: External Reset",
            "echo:Marlin 1.1.0-RC7",
            "echo: Free Memory: 2853  PlannerBufferBytes: 1232",
        ),
        ready_lines=("@5 V1",),  # external power detected about a second after reset
    ),
    "4.x": Dialect(
        name="4.x",
        firmware_version="V4.10.0",
        api_version="V4.0.5",
        device_name_payload="SwiftPro",
        hardware_version="V3.3.1",
        decimals=4,
        terminator="\n",
        plain_ok_terminator="\n",
        boot_lines=(),
        ready_lines=(
            "device name : SwiftPro",
            "soft ver : V4.10.0",
            "api ver : V4.0.5",
            "work mode : 0",
            "@1",
            # `report_parse_result` prints `@5` when the power reading changes, and at boot it changes from
            # "unknown" to "on" (an independent reading of the firmware saw this line right after `@1`).
            "@5 V1",
        ),
    ),
}


def get_dialect(name: str) -> Dialect:
    if name not in DIALECTS:
        raise ValueError(f"unknown firmware dialect {name!r}; expected one of {sorted(DIALECTS)}")
    return DIALECTS[name]


class ProtocolError(ValueError):
    """A request line that cannot be parsed (the firmware answers E21 or ignores it)."""


@dataclass
class Request:
    seq: int | None
    command: str  # e.g. "G0", "P2220"
    params: dict[str, float] = field(default_factory=dict)
    order: tuple[str, ...] = ()  # parameter letters in the order sent (V4 G2204 insists on X, Y, Z, F)
    text: str = ""  # the command as sent, without the sequence number (V3 echoes it back)

    def get(self, letter: str, default: float | None = None) -> float | None:
        return self.params.get(letter, default)


_SEQ = re.compile(r"^#(\d+)")
_COMMAND = re.compile(r"^([GMPS])(\d+)")
_PARAM = re.compile(r"([A-Z])([0-9+\-.]*)")  # V4 sscanf("%[0-9-+.]"): no exponent notation


def parse_request(line: str) -> Request | None:
    """Parse one request line; None for a blank line. Whitespace is stripped and letters upper-cased first,
    as V4 does; V3's Marlin parser accepts the same lines."""
    text = line.strip()
    if not text:
        return None
    compact = re.sub(r"\s+", "", text).upper()
    seq: int | None = None
    match = _SEQ.match(compact)
    if match:
        seq = int(match.group(1))
        compact = compact[match.end() :]
        text = text[text.index(match.group(1)) + len(match.group(1)) :].strip()
    command = _COMMAND.match(compact)
    if command is None:
        raise ProtocolError(f"not a uArm command: {line!r}")
    code = command.group(1) + str(int(command.group(2)))
    params: dict[str, float] = {}
    order: list[str] = []
    rest = compact[command.end() :]
    position = 0
    while position < len(rest):
        param = _PARAM.match(rest, position)
        if param is None or param.end() == position:
            raise ProtocolError(f"unexpected character {rest[position]!r} in {line!r}")
        letter, number = param.group(1), param.group(2)
        try:
            params[letter] = float(number)
        except ValueError:
            raise ProtocolError(f"parameter {letter} of {line!r} is not a number: {number!r}") from None
        order.append(letter)
        position = param.end()
    return Request(seq=seq, command=code, params=params, order=tuple(order), text=text)


def parse_seq(line: str) -> int | None:
    """The sequence number of a line even when the rest cannot be parsed."""
    match = _SEQ.match(re.sub(r"\s+", "", line))
    return int(match.group(1)) if match else None


def format_number(value: float, dialect: Dialect) -> str:
    """Fixed-point with the dialect's decimals (never exponent notation)."""
    text = f"{value:.{dialect.decimals}f}"
    return "0." + "0" * dialect.decimals if text.startswith("-") and float(text) == 0.0 else text


def format_fields(dialect: Dialect, **fields: float) -> str:
    """`X200.00 Y0.00 Z150.00` from X=200, Y=0, Z=150."""
    return " ".join(f"{letter}{format_number(value, dialect)}" for letter, value in fields.items())


def _prefix(seq: int | None) -> str:
    return f"${seq} " if seq is not None else ""


def format_ok(dialect: Dialect, seq: int | None, payload: str | None = None, move: bool = False) -> bytes:
    """`$n ok[ payload]`. V3 ends payload replies (and moves, with an empty payload) with CRLF."""
    if dialect.name == "3.x" and move:
        return f"{_prefix(seq)}ok {dialect.terminator}".encode()
    if payload:
        return f"{_prefix(seq)}ok {payload}{dialect.terminator}".encode()
    return f"{_prefix(seq)}ok{dialect.plain_ok_terminator}".encode()


def format_error(dialect: Dialect, seq: int | None, code: int, move: bool = False) -> bytes:
    """V4 `$n E22`; V3 answers unreachable moves `$n ok E<code> unreachable` plus an empty line."""
    if dialect.name == "3.x" and move:
        return f"{_prefix(seq)}ok E{code} unreachable{dialect.terminator}{dialect.terminator}".encode()
    return f"{_prefix(seq)}E{code}{dialect.terminator}".encode()


def format_unknown_command(dialect: Dialect, request_text: str) -> bytes:
    """V3 prints only an echo line (no `$n` reply, the host times out); V4 answers E20 elsewhere."""
    return f'echo:Unknown command: "{request_text}"{dialect.terminator}'.encode()


def format_event(dialect: Dialect, text: str) -> bytes:
    return f"{text}{dialect.terminator}".encode()


def format_position_report(dialect: Dialect, x: float, y: float, z: float, wrist: float) -> bytes:
    return format_event(dialect, "@3 " + format_fields(dialect, X=x, Y=y, Z=z, R=wrist))
