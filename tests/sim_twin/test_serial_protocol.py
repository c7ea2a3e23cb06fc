import pytest

from sim_twin.serial_protocol import (
    DIALECTS,
    ProtocolError,
    format_error,
    format_number,
    format_ok,
    parse_request,
)


def test_parse_numbered_and_unnumbered_requests() -> None:
    request = parse_request("#12 G0 X200 Y-1.5 Z150 F10000\n")
    assert request.seq == 12 and request.command == "G0" and request.text == "G0 X200 Y-1.5 Z150 F10000"
    assert request.params == {"X": 200.0, "Y": -1.5, "Z": 150.0, "F": 10000.0}
    assert request.order == ("X", "Y", "Z", "F")
    plain = parse_request("p2220")
    assert plain.seq is None and plain.command == "P2220"
    assert parse_request("   \r") is None
    with pytest.raises(ProtocolError):
        parse_request("#3 hello")


def test_number_formats_per_dialect() -> None:
    assert format_number(200, DIALECTS["3.x"]) == "200.00"
    assert format_number(-1e-9, DIALECTS["4.x"]) == "0.0000"
    assert "e" not in format_number(1e-5, DIALECTS["4.x"])


def test_reply_framing_per_dialect() -> None:
    v3, v4 = DIALECTS["3.x"], DIALECTS["4.x"]
    assert format_ok(v3, 5, None) == b"$5 ok\n"
    assert format_ok(v3, 6, None, move=True) == b"$6 ok \r\n"
    assert format_ok(v3, 8, "X200.00") == b"$8 ok X200.00\r\n"
    assert format_error(v3, 10, 22, move=True) == b"$10 ok E22 unreachable\r\n\r\n"
    assert format_ok(v4, None, "V4.10.0") == b"ok V4.10.0\n"
    assert format_error(v4, 4, 22, move=True) == b"$4 E22\n"


def test_ready_lines_and_number_formats_match_the_clients_strict_parser() -> None:
    from uarm import wire

    v3, v4 = DIALECTS["3.x"], DIALECTS["4.x"]
    assert v3.ready_lines == ("@5 V1",)
    assert v4.ready_lines[-2:] == ("@1", "@5 V1")  # 4.x reports power right after its ready line
    for dialect in (v3, v4):
        zero = "0" * dialect.decimals
        payload = f"X{format_number(-0.00001, dialect)} Y1.{zero} Z150.{zero}"
        found = wire.find_reply(format_ok(dialect, 3, payload).decode())
        assert found is not None and dialect.decimals == wire.DECIMALS[dialect.name]
        xyz = wire.parse_xyz(wire.parse_reply(*found).payload, wire.DECIMALS[dialect.name])
        assert list(xyz) == [0.0, 1.0, 150.0]
