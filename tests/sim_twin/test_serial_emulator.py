"""The emulator against a pyserial client: the reference's example exchanges and every injected fault."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import serial

from sim_twin.serial_emulator import UArmSerialEmulator, build_arg_parser, main
from sim_twin.serial_faults import FaultConfig, FaultInjector, fault_config_from


def read_until(
    port: serial.Serial, done: Callable[[list[bytes]], bool], timeout_s: float = 3.0
) -> list[bytes]:
    """Lines read until `done(lines)` or the timeout (never a fixed sleep)."""
    lines: list[bytes] = []
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and not done(lines):
        line = port.readline()
        if line:
            lines.append(line)
    return lines


def fields(line: bytes) -> dict[str, float]:
    """{"X": 230.0, ...} from a reply or report line."""
    return {token[:1]: float(token[1:]) for token in line.decode().split()[2:] if token[:1].isalpha()}


def has(text: bytes) -> Callable[[list[bytes]], bool]:
    return lambda lines: any(text in line for line in lines)


def ask(port: serial.Serial, command: str, expect: bytes, timeout_s: float = 3.0) -> list[bytes]:
    port.write(command.encode() + b"\n")
    return read_until(port, has(expect), timeout_s)


@pytest.fixture()
def open_port(
    request: pytest.FixtureRequest,
) -> Iterator[Callable[..., tuple[UArmSerialEmulator, serial.Serial]]]:
    started: list[tuple[UArmSerialEmulator, serial.Serial]] = []

    def start(dialect: str, faults: FaultConfig | None = None, **kwargs: object):
        emulator = UArmSerialEmulator(
            dialect=dialect, faults=faults, seed=0, boot_delay_s=0.1, **kwargs
        ).start()
        port = serial.Serial(emulator.device_path, 115200, timeout=0.05)
        ready = b"@5 V1"  # 3.x: power seen after boot; 4.x: power reported right after `@1`
        banner = read_until(port, has(ready))
        assert any(ready in line for line in banner), banner
        started.append((emulator, port))
        return emulator, port, banner

    yield start
    for emulator, port in started:
        port.close()
        emulator.stop()
        emulator.twin.close()


def test_v3_example_exchange(open_port) -> None:
    _, port, banner = open_port("3.x")
    assert banner[0] == b"start\r\n" and b"echo:Marlin 1.1.0-RC7\r\n" in banner
    assert ask(port, "#1 P2203", b"$1 ")[-1] == b"$1 ok V3.2.0\r\n"
    assert ask(port, "#2 P2201", b"$2 ")[-1] == b"$2 ok VSwiftPro\r\n"
    assert ask(port, "#3 P2234", b"$3 ")[-1] == b"$3 ok V1\r\n"
    assert ask(port, "#4 M2400 S0", b"$4 ")[-1] == b"$4 ok\n"
    assert ask(port, "#5 M17", b"$5 ")[-1] == b"$5 ok\n"
    assert ask(port, "#6 G0 X220 Y0 Z120 F6000", b"$6 ")[-1] == b"$6 ok \r\n"  # ok when queued
    assert ask(port, "#7 M2200", b"$7 ")[-1] == b"$7 ok V1\r\n"  # still moving
    assert ask(port, "#8 P2220", b"$8 ")[-1] == b"$8 ok X220.00 Y0.00 Z120.00\r\n"  # commanded target
    assert ask(port, "#9 G2204 X5 Y0 Z-5 F5000", b"$9 ")[-1] == b"$9 ok \r\n"
    lines = ask(port, "#10 G0 X0 Y0 Z45 F5000", b"$10 ")
    assert lines[-1] == b"$10 ok E22 unreachable\r\n"
    assert read_until(port, lambda got: len(got) >= 1, 1.0) == [b"\r\n"]
    assert ask(port, "#11 M2222 X200 Y0 Z150 P0", b"$11 ")[-1] == b"$11 ok V1\r\n"
    assert ask(port, "#12 M2231 V1", b"$12 ")[-1] == b"$12 ok\n"
    assert ask(port, "#13 P2231", b"$13 ")[-1] == b"$13 ok V1\r\n"
    assert ask(port, "#14 P2233", b"$14 ")[-1] == b"$14 ok V0\r\n"
    assert ask(port, "#15 M2120 V0.05", b"@3 ")[-1].startswith(b"@3 X")
    assert ask(port, "#16 M2120 V0", b"$16 ")
    lines = ask(port, "#17 M9999", b"Unknown", 1.0)
    assert b'echo:Unknown command: "M9999"\r\n' in lines
    assert not read_until(port, has(b"$17"), 0.5)  # no $17 reply at all: the host times out
    assert ask(port, "P2220", b"ok X")[-1] == b"ok X225.00 Y0.00 Z115.00\r\n"


def test_v3_tip_switch_event_and_grab(open_port) -> None:
    emulator, port, _ = open_port("3.x")
    cube = emulator.twin.cube_position_mm()
    top = cube[2] + emulator.twin.cube_size_mm / 2
    ask(port, f"#1 G0 X{cube[0]:.2f} Y{cube[1]:.2f} Z{top + 10:.2f} F12000", b"$1 ")
    ask(port, "#2 M2231 V1", b"$2 ")
    ask(port, f"#3 G0 X{cube[0]:.2f} Y{cube[1]:.2f} Z{top - 0.5:.2f} F3000", b"$3 ")
    assert b"@6 N0 V1\r\n" in read_until(port, has(b"@6 N0 V1"))
    assert ask(port, "#4 P2231", b"$4 ")[-1] == b"$4 ok V2\r\n"


def test_v4_example_exchange(open_port) -> None:
    _, port, banner = open_port("4.x")
    assert banner == [
        b"device name : SwiftPro\n",
        b"soft ver : V4.10.0\n",
        b"api ver : V4.0.5\n",
        b"work mode : 0\n",
        b"@1\n",
        b"@5 V1\n",
    ]
    assert ask(port, "#1 P2203", b"$1 ")[-1] == b"$1 ok V4.10.0\n"
    port.write(b"#2 G0 X230 Y0 Z120 F100\n")
    assert not read_until(port, has(b"$2 "), 0.15)  # no reply while moving ...
    assert ask(port, "#3 P2220", b"$3 ")[-1].startswith(b"$3 ok X")  # ... but P commands answer at once
    assert read_until(port, has(b"$2 "))[-1] == b"$2 ok\n"  # after the arm is idle
    pose = ask(port, "#3 P2220", b"$3 ")[-1]  # from the encoders: the measured pose, 4 decimals
    assert pose.startswith(b"$3 ok X229.9") or pose.startswith(b"$3 ok X230.0")
    assert abs(fields(pose)["Z"] - 120.0) < 0.3 and pose.endswith(b"\n") and b"." in pose
    assert ask(port, "#4 G0 X-50 Y0 Z100 F100", b"$4 ")[-1] == b"$4 E22\n"
    assert ask(port, "#5 M2200", b"$5 ")[-1] == b"$5 E20\n"
    assert ask(port, "#6 G2204 X5 Y5", b"$6 ")[-1] == b"$6 E21\n"
    assert ask(port, "#7 M2122 V1", b"$7 ")[-1] == b"$7 ok\n"
    lines = ask(port, "#71 G2204 X5 Y0 Z0 F100", b"@9 V0")
    assert b"$71 ok\n" in lines and lines[-1] == b"@9 V0\n"
    report = ask(port, "#8 M2120 V0.1", b"@3 ")[-1]
    assert report.startswith(b"@3 X") and report.endswith(b" R90.0000\n")
    assert abs(float(report.split()[1][1:]) - 235.0) < 0.3
    ask(port, "#81 M2121", b"$81 ")
    assert ask(port, "#9 M2019", b"$9 ")[-1] == b"$9 ok\n"
    assert ask(port, "#10 G0 X200 Y0 Z150 F100", b"$10 ")[-1] == b"$10 E27\n"


@pytest.mark.parametrize("dialect", ["3.x", "4.x"])
def test_dropped_lines_are_never_received(open_port, dialect: str) -> None:
    emulator, port, _ = open_port(dialect)
    emulator.faults.config = FaultConfig(drop_rate=1.0)
    assert not ask(port, "#1 P2203", b"$1 ", 0.5)
    assert emulator.faults.counts["dropped"] >= 1


def test_duplicated_lines_arrive_twice(open_port) -> None:
    emulator, port, _ = open_port("4.x")
    emulator.faults.config = FaultConfig(duplicate_rate=1.0)
    port.write(b"#1 P2203\n")
    lines = read_until(port, lambda got: len(got) >= 2)
    assert lines == [b"$1 ok V4.10.0\n", b"$1 ok V4.10.0\n"]


def test_garbled_lines_differ_from_the_true_reply(open_port) -> None:
    emulator, port, _ = open_port("4.x")
    emulator.faults.config = FaultConfig(garble_rate=1.0)
    for seq in range(1, 6):
        port.write(f"#{seq} P2203\n".encode())
        lines = read_until(port, lambda got: len(got) >= 1, 1.0)
        assert lines and lines[0] != f"${seq} ok V4.10.0\n".encode()
    assert emulator.faults.counts["garbled"] == 5


def test_missing_reply_but_the_command_still_runs(open_port) -> None:
    emulator, port, _ = open_port("4.x")
    emulator.faults.config = FaultConfig(no_reply_rate=1.0)
    assert not ask(port, "#1 M2231 V1", b"$1 ", 0.5)
    emulator.faults.config = FaultConfig()
    assert ask(port, "#2 P2231", b"$2 ")[-1] == b"$2 ok V1\n"


@pytest.mark.parametrize("dialect", ["3.x", "4.x"])
def test_board_reset_prints_the_banner_and_keeps_the_pose(open_port, dialect: str) -> None:
    emulator, port, banner = open_port(dialect)
    ask(port, "#1 G0 X240 Y20 Z110 F6000", b"$1 ")
    read_until(port, lambda got: not emulator.firmware.is_moving(), 3.0)
    emulator.inject_board_reset()
    after_reset = read_until(port, lambda got: got[-len(banner) :] == banner)
    assert after_reset[-len(banner) :] == banner
    pose = ask(port, "#2 P2220", b"$2 ")[-1]
    assert b"X240.00" in pose or b"X240.0000" in pose or b"X239.9" in pose


def test_port_vanishes_and_comes_back_behind_the_link(open_port, tmp_path: Path) -> None:
    link = tmp_path / "ttyUARM"
    emulator, port, _ = open_port("4.x", link=link)
    assert link.resolve() == Path(emulator.device_path).resolve()
    emulator.inject_port_vanish(0.3)
    with pytest.raises(serial.SerialException):
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            port.write(b"#1 P2203\n")
            port.readline()
    port.close()
    deadline = time.monotonic() + 3.0
    while emulator.generation < 2 and time.monotonic() < deadline:
        emulator._stop.wait(0.01)
    assert emulator.generation == 2 and emulator.device_path  # a new pty (the kernel may reuse the number)
    assert link.resolve() == Path(emulator.device_path).resolve()
    again = serial.Serial(str(link), 115200, timeout=0.05)
    try:
        assert read_until(again, has(b"@1"))
        assert ask(again, "#2 P2203", b"$2 ")[-1] == b"$2 ok V4.10.0\n"
    finally:
        again.close()


def test_main_prints_the_device_path_and_stops_on_sigterm(tmp_path: Path) -> None:
    import subprocess
    import sys

    process = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "import sys; from sim_twin.serial_emulator import main; sys.exit(main(sys.argv[1:]))",
            "--dialect",
            "3.x",
            "--seed",
            "1",
        ],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        path = process.stdout.readline().strip()
        assert path.startswith("/dev/")
        port = serial.Serial(path, 115200, timeout=0.05)
        assert read_until(port, has(b"@5 V1"), 5.0)
        assert ask(port, "#1 P2203", b"$1 ")[-1] == b"$1 ok V3.2.0\r\n"
        port.close()
    finally:
        process.terminate()
        assert process.wait(timeout=10) == 0
    assert callable(main)


def test_the_fault_flags_are_generated_from_fault_config(capsys: pytest.CaptureFixture[str]) -> None:
    parser = build_arg_parser()
    assert fault_config_from(parser.parse_args([])) == FaultConfig()  # every default is the declaration's
    args = parser.parse_args(["--drop-rate", "0.1", "--garble-kinds", "truncate", "digit", "--burst-lines", "3",
                              "--reset-every", "5", "--vanish-for", "0.5", "--command-loss-rate", "0.02"])
    assert fault_config_from(args) == FaultConfig(drop_rate=0.1, garble_kinds=("truncate", "digit"), burst_lines=3,
                                                  reset_every_s=5.0, vanish_for_s=0.5, command_loss_rate=0.02)
    assert main(["--no-reply-rate", "1.5"]) == 2  # refused before a pty is opened, one line naming it
    assert capsys.readouterr().err.strip() == "twin-serial: no_reply_rate must be in [0, 1], got 1.5"


# ------------------------------------------------------------------------------------- faults of a real line
def _injector(seed: int = 0, **config: object) -> FaultInjector:
    return FaultInjector(FaultConfig(**config), seed)


def test_a_truncated_line_is_a_prefix_and_sometimes_loses_its_line_end() -> None:
    faults = _injector(garble_rate=1.0, garble_kinds=("truncate",))
    line = b"$12 ok X185.9600 Y5.4800 Z41.8600\n"
    outputs = [faults.outgoing(line, True)[0] for _ in range(40)]
    assert all(line.startswith(out.rstrip(b"\n")) and len(out.rstrip(b"\n")) < len(line) - 1 for out in outputs)
    endings = {out.endswith(b"\n") for out in outputs}
    assert endings == {True, False}  # a cut line may run into the next one
    assert faults.counts["truncated"] == 40


def test_a_changed_digit_keeps_the_format_and_changes_one_digit() -> None:
    faults = _injector(garble_rate=1.0, garble_kinds=("digit",))
    line = b"$3 ok X200.0000 Y0.0000 Z150.0000\n"
    for _ in range(30):
        out = faults.outgoing(line, True)[0]
        assert len(out) == len(line) and out != line
        differ = [i for i in range(len(line)) if out[i] != line[i]]
        assert len(differ) == 1 and chr(out[differ[0]]).isdigit()


def test_bursts_lose_runs_of_consecutive_lines() -> None:
    faults = _injector(seed=3, burst_rate=0.05, burst_lines=4)
    kept = [bool(faults.outgoing(b"@3 X1.00 Y2.00 Z3.00 R90.00\r\n", False)) for _ in range(2000)]
    runs, length = [], 0
    for ok in kept:
        if not ok:
            length += 1
        elif length:
            runs.append(length)
            length = 0
    assert runs and all(run % 4 == 0 for run in runs)  # whole bursts (back-to-back ones add up)
    assert faults.counts["bursts"] * 4 == faults.counts["burst_lost"]


def test_faults_are_seeded() -> None:
    config = {"drop_rate": 0.2, "garble_rate": 0.2, "duplicate_rate": 0.2, "command_loss_rate": 0.2}

    def trace(seed: int) -> list[object]:
        faults = _injector(seed, **config)
        line = b"$1 ok X1.00 Y2.00 Z3.00\r\n"
        return [(faults.incoming(b"#1 P2220\n"), faults.outgoing(line, True)) for _ in range(50)]

    assert trace(5) == trace(5) and trace(5) != trace(6)


def test_fault_config_rejects_bad_values() -> None:
    with pytest.raises(ValueError, match="command_loss_rate"):
        FaultConfig(command_loss_rate=1.5)
    with pytest.raises(ValueError, match="garble_kinds"):
        FaultConfig(garble_kinds=("flip",))
    with pytest.raises(ValueError, match="burst_lines"):
        FaultConfig(burst_lines=0)


def test_a_command_lost_before_the_board_is_not_run(open_port) -> None:
    emulator, port, _ = open_port("4.x")
    emulator.faults.config = FaultConfig(command_loss_rate=1.0)
    assert not ask(port, "#1 M2231 V1", b"$1 ", 0.5)
    emulator.faults.config = FaultConfig()
    assert ask(port, "#2 P2231", b"$2 ")[-1] == b"$2 ok V0\n"  # the pump never came on
    assert emulator.faults.counts["command_lost"] == 1


# ------------------------------------------------------------------------------------- 4.x suspend, real time
def _z(port: serial.Serial, seq: int) -> float:
    return fields(ask(port, f"#{seq} P2220", f"${seq} ".encode())[-1])["Z"]


@pytest.mark.slow
def test_4x_suspend_pauses_the_move_and_resume_finishes_it(open_port) -> None:
    emulator, port, _ = open_port("4.x")
    port.write(b"#1 G0 X200 Y0 Z100 F40\n")  # 50 mm at 40 mm/s
    read_until(port, lambda got: emulator.twin.position_mm()[2] < 140.0, 3.0)
    assert ask(port, "#2 S1000 V0", b"$2 ")[-1] == b"$2 ok\n"
    held = _z(port, 3)
    assert 100.5 < held < 140.5
    lines = read_until(port, has(b"$1 "), 0.5)
    assert not any(b"$1 " in line for line in lines)  # no reply while held
    assert abs(_z(port, 4) - held) < 0.5  # it stays where it paused
    assert ask(port, "#5 S1000 V1", b"$5 ")[-1] == b"$5 ok\n"
    assert any(b"$1 ok" in line for line in read_until(port, has(b"$1 "), 4.0))  # finished, then answered
    assert abs(_z(port, 6) - 100.0) < 0.5


def test_4x_realtime_characters_act_anywhere_in_the_stream(open_port) -> None:
    emulator, port, _ = open_port("4.x")
    port.write(b"?")
    status = read_until(port, has(b"<"), 2.0)
    assert status and status[-1].startswith(b"<Idle,MPos:")
    x, y, z = (float(v) for v in status[-1].split(b"MPos:")[1].split(b",WPos")[0].split(b","))
    assert abs(x - 200.0) < 0.5 and abs(y) < 0.5 and abs(z - 150.0) < 0.5
    port.write(b"#1 G0 X200 Y0 Z100 F40\n")
    read_until(port, lambda got: emulator.twin.position_mm()[2] < 140.0, 3.0)
    port.write(b"#2 P22!20\n")  # a feed hold inside a line is taken out of it; the line still parses
    assert ask(port, "", b"$2 ")[-1].startswith(b"$2 ok X")
    assert emulator.firmware.suspended
    port.write(b"?")
    assert read_until(port, has(b"<Hold"), 2.0)
    port.write(b"~")
    assert any(b"$1 ok" in line for line in read_until(port, has(b"$1 "), 4.0))
    port.write(b"\x18")  # soft reset: the board restarts
    assert read_until(port, has(b"@1"), 3.0) and emulator.boots == 2


def test_3x_has_no_realtime_characters(open_port) -> None:
    _, port, _ = open_port("3.x")
    assert ask(port, "#1 P2203?", b"$1 ")[-1] == b"$1 E21\r\n"


# ------------------------------------------------------------------------------------- DTR on open
def test_opening_resets_the_board_only_when_closing_dropped_dtr(open_port) -> None:
    import termios

    emulator, port, _ = open_port("3.x")
    assert emulator.boots == 1
    port.close()  # pyserial leaves HUPCL set: closing drops DTR
    deadline = time.monotonic() + 3.0
    while emulator.connected and time.monotonic() < deadline:
        emulator._stop.wait(0.01)
    again = serial.Serial(emulator.device_path, 115200, timeout=0.05)
    try:
        assert read_until(again, has(b"@5 V1"), 3.0) and emulator.boots == 2  # DTR rose again: a reset
        attributes = termios.tcgetattr(again.fd)
        attributes[2] &= ~termios.HUPCL  # `stty -hupcl`
        termios.tcsetattr(again.fd, termios.TCSANOW, attributes)
    finally:
        again.close()
    deadline = time.monotonic() + 3.0
    while emulator.connected and time.monotonic() < deadline:
        emulator._stop.wait(0.01)
    third = serial.Serial(emulator.device_path, 115200, timeout=0.05)
    try:
        assert ask(third, "#1 P2203", b"$1 ")[-1] == b"$1 ok V3.2.0\r\n"  # no banner, no boot: it just answers
        assert emulator.boots == 2
    finally:
        third.close()
