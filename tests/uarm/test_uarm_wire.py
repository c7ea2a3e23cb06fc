"""Host-side wire format: fixed-point numbers, request lines, id wrapping, replies found anywhere in a line and
parsed strictly per dialect (a cut or corrupted number is rejected, never read), plausibility of poses."""

from __future__ import annotations

import numpy as np
import pytest

from uarm import wire


def test_numbers_are_fixed_point_without_exponent_or_negative_zero() -> None:
    assert wire.format_number(1e-5) == "0.00"
    assert wire.format_number(-1e-5) == "0.00"
    assert wire.format_number(1e6) == "1000000.00"
    assert wire.format_number(-12.5) == "-12.50" and wire.format_number(3) == "3.00"
    assert wire.wire_value(200.004) == 200.0
    with pytest.raises(ValueError, match="non-finite"):
        wire.format_number(float("nan"))


def test_request_lines_keep_field_order_and_refuse_realtime_characters() -> None:
    command = wire.build_command("G0", X=200, Y=-0.0001, Z=150, F=6000)
    assert command == "G0 X200.00 Y0.00 Z150.00 F6000.00"
    assert wire.format_request(7, command) == b"#7 G0 X200.00 Y0.00 Z150.00 F6000.00\n"
    for bad in ("M2231 V1!", "P2220?", "G0 X1\nG0 X2", "M17~"):
        with pytest.raises(ValueError, match="intercepts"):
            wire.format_request(1, bad)


def test_sequence_counter_wraps_to_one_and_skips_ids_awaiting_replies() -> None:
    counter = wire.SequenceCounter(limit=4)
    assert [counter.next() for _ in range(5)] == [1, 2, 3, 4, 1]
    assert counter.next(in_use={2, 3}) == 4
    assert counter.next(in_use={1}) == 2
    with pytest.raises(RuntimeError, match="awaiting"):
        counter.next(in_use={1, 2, 3, 4})
    assert wire.SequenceCounter().limit == wire.MAX_SEQ == 9999


@pytest.mark.parametrize(
    ("line", "seq", "error", "payload"),
    [
        ("$12 ok V1", 12, None, ("V1",)),
        ("$3 ok X200.0000 Y0.0000 Z150.0000", 3, None, ("X200.0000", "Y0.0000", "Z150.0000")),
        ("$6 ok ", 6, None, ()),  # V3 move accepted: trailing space, empty payload
        ("$16 OK V2.2.1", 16, None, ("V2.2.1",)),  # old firmware upper-cases the status
        ("$4 E22", 4, 22, ()),
        ("$10 ok E22 unreachable", 10, 22, ()),  # V3 refuses an unreachable move with "ok"
        ("value:512      value2:498$5 ok V2", 5, None, ("V2",)),  # V4 UART_DEBUG text in front
        ("\ufffd\ufffd#@!$8 E27", 8, 27, ()),
    ],
)
def test_replies_are_found_anywhere_in_a_line(line: str, seq: int, error: int | None, payload: tuple) -> None:
    found = wire.find_reply(line)
    assert found is not None and found[0] == seq
    reply = wire.parse_reply(*found)
    assert (reply.seq, reply.error_code, reply.payload) == (seq, error, payload)
    assert reply.ok is (error is None)


def test_corrupted_replies_and_payloads_are_detected() -> None:
    with pytest.raises(wire.WireError):
        wire.parse_reply(*wire.find_reply("$4 o% X1"))
    with pytest.raises(wire.WireError):
        wire.parse_xyz(wire.parse_reply(*wire.find_reply("$4 ok X2?0.00 Y0.00 Z1.00")).payload, 2)
    with pytest.raises(wire.WireError):
        wire.parse_value(("V&",), (0, 1, 2))
    with pytest.raises(wire.WireError):
        wire.parse_value(("V7",), (0, 1, 2))
    with pytest.raises(wire.WireError):
        wire.parse_version(("V4.1|.0",))
    assert wire.find_reply("%4 ok V1") is None and wire.find_reply("$4?ok V1") is None


def test_events_versions_and_boot_lines() -> None:
    report = wire.find_event("@3 X200.00 Y-1.50 Z150.00 R90.00")
    assert report is not None and report.code == 3
    np.testing.assert_allclose(wire.parse_report(report.tokens, 2), [200.0, -1.5, 150.0])
    ready = wire.find_event("#@!@1")
    assert ready is not None and ready.code == 1 and ready.tokens == ()
    assert wire.find_event("@3?X200.00") is None
    np.testing.assert_allclose(wire.parse_angles(("B90.00", "L45.00", "R30.00"), 2), [90.0, 45.0, 30.0])
    assert wire.parse_version(("V4.10.0",)) == (4, 10, 0)
    assert wire.dialect_of_version((3, 2, 0)) == "3.x" and wire.dialect_of_version((4, 10, 0)) == "4.x"
    with pytest.raises(ValueError, match="old 2.x protocol"):
        wire.dialect_of_version((2, 2, 1))
    for line in ("start", "echo: External Reset", "echo:Marlin 1.1.0-RC7", "device name : SwiftPro"):
        assert wire.is_boot_line(line)
    assert not wire.is_boot_line('echo:Unknown command: "M9999"') and not wire.is_boot_line("restart")


@pytest.mark.parametrize(
    ("dialect", "payload", "expected"),
    [
        ("3.x", "X200.00 Y-1.50 Z150.00", (200.0, -1.5, 150.0)),
        ("4.x", "X185.9600 Y5.4800 Z41.8600", (185.96, 5.48, 41.86)),
        ("4.x", "X200.0000 Y-0.0000 Z150.0000", (200.0, 0.0, 150.0)),  # C prints negative zero
    ],
)
def test_positions_parse_in_each_dialects_exact_format(dialect: str, payload: str, expected: tuple) -> None:
    np.testing.assert_allclose(wire.parse_xyz(payload.split(), wire.DECIMALS[dialect]), expected)


@pytest.mark.parametrize(
    ("dialect", "payload"),
    [
        ("4.x", "X185.9600 Y5.4800 Z41"),  # cut short: z would read 41.00 while the arm is at 41.86
        ("4.x", "X185.9600 Y5.4800 Z41.8"),
        ("4.x", "X185.9600 Y5.4800 Z41."),
        ("4.x", "X185.9600 Y5.4800"),  # a whole field cut
        ("4.x", "X185.9600 Y5.4800 Z"),
        ("3.x", "X200.00 Y0.00 Z1"),  # `Z1` from `Z150.00`: 149 mm off
        ("3.x", "X200.0000 Y0.0000 Z150.0000"),  # the other dialect's format
        ("4.x", "X200.00 Y0.00 Z150.00"),
        ("3.x", "Y0.00 X200.00 Z150.00"),  # fields out of order
        ("3.x", "X200.00 Y0.00 Z150.00 Z150.00"),  # an extra field
        ("3.x", "X200.00 Y0.00 Z1e2"),
        ("3.x", "X2 00.00 Y0.00 Z150.00"),
    ],
)
def test_truncated_or_malformed_positions_are_rejected(dialect: str, payload: str) -> None:
    with pytest.raises(wire.WireError):
        wire.parse_xyz(payload.split(), wire.DECIMALS[dialect])


def test_cut_reports_angles_values_errors_and_versions_are_rejected() -> None:
    np.testing.assert_allclose(wire.parse_report("X200.00 Y0.00 Z150.00 R90.00".split(), 2), [200.0, 0.0, 150.0])
    for cut in ("X200.00 Y0.00 Z150.00 R9", "X200.00 Y0.00 Z150.00", "X200.00 Y0.00 Z15"):
        with pytest.raises(wire.WireError):
            wire.parse_report(cut.split(), 2)  # a cut `@3` report is not a position
    with pytest.raises(wire.WireError):
        wire.parse_angles(("B90.0000", "L45.0000", "R3"), 4)
    assert wire.parse_value(("V2",), (0, 1, 2)) == 2
    for bad in (("V",), ("V1.0",), ("V1", "V2"), ()):
        with pytest.raises(wire.WireError):
            wire.parse_value(bad, (0, 1, 2))
    for cut in ("$4 E2", "$4 E", "$4 E22 X", "$10 ok E22", "$10 ok E22 unreach", "$10 ok E2 unreachable"):
        with pytest.raises(wire.WireError):
            wire.parse_reply(*wire.find_reply(cut))
    for version in ("V4.10.0", "V3.2.0"):
        for end in range(1, len(version)):  # every cut of a version line
            with pytest.raises(wire.WireError):
                wire.parse_version((version[:end],))


def test_a_reply_whose_line_end_was_lost_runs_into_the_next_and_both_are_found() -> None:
    found = wire.find_replies("$4 ok X185.96$5 ok V1")
    assert [seq for seq, _ in found] == [4, 5]
    with pytest.raises(wire.WireError):
        wire.parse_xyz(wire.parse_reply(*found[0]).payload, 4)
    assert wire.parse_value(wire.parse_reply(*found[1]).payload, (0, 1)) == 1
    assert wire.find_replies("@3 X1.00") == [] and wire.find_reply("$7 ok V0") == (7, "$7 ok V0")


def test_plausibility_needs_two_independent_sources_to_agree() -> None:
    measured = np.array([185.96, 5.48, 41.86])
    assert wire.poses_agree(measured, measured + 0.3, 0.6)
    changed_digit = np.array([185.96, 5.48, 47.86])  # every format check passes, the value is wrong
    assert not wire.poses_agree(changed_digit, measured, 0.5)
    assert not wire.poses_agree(changed_digit, np.array([185.0, 5.0, 41.9]), 0.5)
