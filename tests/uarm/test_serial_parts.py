"""The serial client's three parts on their own, each against the serial emulator's fault model on a pty:
the request/reply channel (no session above it), the board session (no moves), move confirmation per dialect
(a session and one confirmer, no backend). `test_uarm_serial.py` tests them together through `SerialArmBackend`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from sim_twin.serial_faults import FaultConfig
from tests.uarm.helpers import BACKEND_KWARGS, Rig, ScriptedFaults, cut_to, replace_text, wait_until
from uarm import wire
from uarm.backend import ArmError, ArmRefused, MoveInterrupted
from uarm.serial_channel import SerialChannel
from uarm.serial_moves import MoveConfirmation, V3MoveConfirmation, V4MoveConfirmation
from uarm.serial_session import BoardSession

HOME = np.array([200.0, 0.0, 150.0])  # the twin's start pose
RETRY_S = 0.1


def _value(tokens: tuple[str, ...]) -> int:
    return wire.parse_value(tokens, (0, 1))


def _asked(rig: Rig, mark: int, command: str) -> list[str]:
    """The request lines for `command` that reached the emulated board since `mark`."""
    return [line for line in rig.received_since(mark) if line.split(" ", 1)[-1].startswith(command)]


# ---------------------------------------------------------------------------------------------- the channel
class ChannelRig:
    """A bare channel on an emulated board: lines that are no reply are collected, sending may be refused."""

    def __init__(self, rig: Rig) -> None:
        self.rig = rig
        self.lines: list[str] = []
        self.refusal: str | None = None
        self.channel = SerialChannel(
            rig.emulator.device_path,
            115200,
            command_timeout_s=0.4,
            retry_interval_s=RETRY_S,
            on_line=lambda text, repeated: self.lines.append(text),
            refuse_send=lambda: self.refusal,
        )
        self.channel.wanted_open = True
        self.channel.open_port()
        # The open resets the board, which discards what it is sent while it boots: asked again until it answers.
        self.channel.request("P2203", timeout_s=3.0)
        self.channel.counters.retries = self.channel.counters.timeouts = 0


@pytest.fixture()
def channel_rig(rigs: Callable[..., Rig], dialect: str) -> Iterator[ChannelRig]:
    part = ChannelRig(rigs(dialect, connect=False, scripted=ScriptedFaults()))
    yield part
    part.channel.shutdown(part.channel.link, "test over")


@pytest.mark.parametrize("where", ["before", "after"])
def test_channel_an_unanswered_request_is_asked_again_under_a_new_id(channel_rig: ChannelRig, where: str) -> None:
    rig, channel = channel_rig.rig, channel_rig.channel
    scripted = rig.emulator.faults
    (scripted.lose_before if where == "before" else scripted.lose_reply)["P2234"] = 1
    mark = len(rig.received)
    reply = channel.request("P2234", validate=_value)
    assert reply.ok and _value(reply.payload) == 1
    asked = _asked(rig, mark, "P2234")
    sent = 1 + channel.counters.retries
    assert channel.counters.retries >= 1 and channel.counters.timeouts == 0
    assert len(asked) == sent - (1 if where == "before" else 0)  # lost before the board: it never reached it
    assert len({line.split(" ")[0] for line in asked}) == len(asked)  # each ask under its own id


def test_channel_a_corrupted_reply_is_never_used_and_asked_at_once(channel_rig: ChannelRig, dialect: str) -> None:
    rig, channel = channel_rig.rig, channel_rig.channel
    rig.emulator.faults.rewrite_reply["P2220"] = [cut_to("X2")]  # "ok X2": passes as a reply, not as a position
    decimals = wire.DECIMALS[dialect]
    mark = len(rig.received)
    reply = channel.request("P2220", validate=lambda tokens: wire.parse_xyz(tokens, decimals))
    assert len(_asked(rig, mark, "P2220")) == 2  # the cut answer was not used: asked again
    assert reply.ok and channel.counters.garbled_lines == 1 and "corrupted reply" in channel.last_error
    if dialect == "4.x":  # 3.x P2220 answers the commanded target, the same value here
        np.testing.assert_allclose(wire.parse_xyz(reply.payload, decimals), HOME, atol=0.5)


def test_channel_a_duplicated_reply_never_answers_the_next_request(rigs: Callable[..., Rig], dialect: str) -> None:
    part = ChannelRig(rigs(dialect, connect=False, scripted=ScriptedFaults(FaultConfig(duplicate_rate=1.0))))
    try:
        for _ in range(3):  # each reply arrives twice: the copy must not answer the query after it
            assert wire.parse_version(part.channel.request("P2203", validate=wire.parse_version).payload)
            assert _value(part.channel.request("P2234", validate=_value).payload) == 1
        wait_until(lambda: part.channel.counters.duplicate_replies >= 5, what="the duplicates counted")
        assert part.channel.counters.garbled_lines == 0  # no copy was taken for the answer to another request
    finally:
        part.channel.shutdown(part.channel.link, "test over")


def test_channel_hands_every_line_that_is_no_reply_to_on_line(channel_rig: ChannelRig) -> None:
    channel_rig.rig.emulator.inject_power(False)
    wait_until(lambda: "@5 V0" in channel_rig.lines, what="the power event handed on")
    assert not any(line.startswith("$") for line in channel_rig.lines)  # replies went to their requests


def test_channel_a_refused_or_stopped_send_writes_nothing(channel_rig: ChannelRig) -> None:
    rig, channel = channel_rig.rig, channel_rig.channel
    mark = len(rig.received)
    channel_rig.refusal = "the board is rebooting"
    with pytest.raises(ArmError, match="'P2234' not sent, the board is rebooting"):
        channel.request("P2234")
    assert channel.request("P2203", while_booting=True).ok  # a probe is sent to a booting board
    channel_rig.refusal = None
    generation = channel.stop_generation
    channel.count_stop()
    with pytest.raises(MoveInterrupted, match="stop"):
        channel.request("G0 X210 Y0 Z150 F100", gate_generation=generation)
    assert [line.split(" ", 1)[1] for line in rig.received_since(mark)] == ["P2203"]


def test_channel_failing_the_pending_requests_ends_their_wait_at_once(channel_rig: ChannelRig) -> None:
    rig, channel = channel_rig.rig, channel_rig.channel
    rig.emulator.faults.lose_before["P2234"] = 1000  # unanswered until its timeout
    timer = threading.Timer(0.1, lambda: _fail_all(channel, "the board reset"))
    started = time.monotonic()
    timer.start()
    with pytest.raises(ArmError, match="the board reset .*while waiting for the reply to '#.* P2234'"):
        channel.request("P2234", timeout_s=5.0)
    timer.join()
    assert time.monotonic() - started < 4.0 and channel.counters.timeouts == 0


def _fail_all(channel: SerialChannel, message: str) -> None:
    with channel.lock:
        channel.fail_pending_locked(message)


# ---------------------------------------------------------------------------------------------- the session
def _session(rig: Rig, **overrides: object) -> BoardSession:
    kwargs = {
        "dialect": None,
        "command_timeout_s": BACKEND_KWARGS["command_timeout_s"],
        "boot_timeout_s": BACKEND_KWARGS["boot_timeout_s"],
        "retry_interval_s": RETRY_S,
        "pose_tolerance_mm": 0.5,
        "reconnect_attempts": 4,
        "reconnect_backoff_s": 0.05,
        "report_interval_s": 0.1,
        "on_event": None,
        **overrides,
    }
    session = BoardSession(rig.emulator.device_path, 115200, **kwargs)
    session.channel.wanted_open = True
    return session


@pytest.fixture()
def session_rig(rigs: Callable[..., Rig], dialect: str) -> Iterator[tuple[Rig, BoardSession]]:
    rig = rigs(dialect, connect=False, scripted=ScriptedFaults())
    session = _session(rig)
    yield rig, session
    session.channel.shutdown(session.channel.link, "test over")


def test_session_a_lost_ready_line_is_probed_and_the_board_set_up(session_rig, dialect: str) -> None:
    rig, session = session_rig
    rig.emulator.faults.drop_events["@1" if dialect == "4.x" else "@5 V1"] = 1
    session.reconnect()
    assert session.dialect == dialect and session.firmware.startswith("V3." if dialect == "3.x" else "V4.")
    with session.lock:
        assert session.state() == "ready" and session.power is True
    asked = [line.split(" ", 1)[1] for line in rig.received]
    for setting in ("M2400 S0", "M17", "M2122 V1", "M2231 V0"):
        assert setting in asked
    np.testing.assert_allclose(session.last_pose, HOME, atol=0.5)


def test_session_a_reset_fails_the_waiting_request_and_the_next_call_sets_up_again(session_rig) -> None:
    rig, session = session_rig
    session.reconnect()
    rig.emulator.faults.lose_reply["P2231"] = 20  # a request waiting when the board resets
    timer = threading.Timer(0.1, rig.emulator.inject_board_reset)
    timer.start()
    with pytest.raises(ArmError, match="the board reset"):
        session.query("P2231", _value, timeout_s=5.0)
    timer.join()
    assert session.counters.board_resets == 1 and session.needs_init
    mark = len(rig.received)
    session.ensure_ready()
    assert not session.needs_init and _asked(rig, mark, "P2203")  # the firmware was asked again
    assert session.counters.reconnects == 0  # the same port: a reset is not a re-open


def test_session_an_agreed_reading_outvotes_a_changed_digit(session_rig) -> None:
    rig, session = session_rig
    session.reconnect()
    rig.emulator.faults.rewrite_reply["P2231"] = [replace_text("V0", "V1")]  # a format-valid wrong answer
    assert session.query_agreed("P2231", lambda tokens: wire.parse_value(tokens, (0, 1, 2))) == 0
    assert session.counters.disagreeing_readings == 1


def test_session_power_lost_and_back_repeats_the_setup_without_a_reset(session_rig) -> None:
    rig, session = session_rig
    session.reconnect()
    rig.emulator.inject_power(False)
    wait_until(lambda: session.power is False, what="the power loss seen")
    rig.emulator.inject_power(True)
    wait_until(lambda: session.needs_init, what="the set-up asked for again")
    assert session.counters.power_lost == 1 and session.counters.power_restored == 1
    assert session.counters.board_resets == 0
    session.ensure_ready()
    assert not session.needs_init and session.power is True


# ---------------------------------------------------------------------------------------------- move confirmation
@pytest.fixture()
def moves_rig(rigs: Callable[..., Rig], dialect: str) -> Iterator[tuple[Rig, BoardSession, MoveConfirmation]]:
    rig = rigs(dialect, connect=False, scripted=ScriptedFaults(), time_scale=3.0)
    session = _session(rig)
    session.reconnect()
    kind = V3MoveConfirmation if dialect == "3.x" else V4MoveConfirmation
    moves = kind(session, move_timeout_s=6.0, move_margin_s=1.5, arrival_tolerance_mm=1.0)
    yield rig, session, moves
    session.channel.shutdown(session.channel.link, "test over")


def _move(moves: MoveConfirmation, target: np.ndarray, speed: float = 150.0) -> np.ndarray:
    moves.speed_mm_per_s = speed
    feed = speed * 60.0 if moves.dialect == "3.x" else speed  # mm/min on 3.x, mm/s on 4.x
    command = wire.build_command("G0", X=target[0], Y=target[1], Z=target[2], F=feed)
    return moves.execute(target, command, moves.channel.stop_generation)


@pytest.mark.parametrize("where", ["before", "after"])
def test_moves_a_lost_move_or_reply_still_arrives_once(moves_rig, dialect: str, where: str) -> None:
    rig, session, moves = moves_rig
    scripted = rig.emulator.faults
    (scripted.lose_before if where == "before" else scripted.lose_reply)["G0 "] = 1
    target = np.array([215.0, 20.0, 130.0])
    mark = len(rig.received)
    pose = _move(moves, target)
    assert np.linalg.norm(pose - target) < 1.0 and np.linalg.norm(rig.twin.position_mm() - target) < 1.0
    counters = session.counters
    if dialect == "4.x":  # settled from the encoders: resent when it never started, confirmed when it ran
        assert (counters.lost_moves_resent, counters.moves_confirmed_by_polling) == (
            (1, 0) if where == "before" else (0, 1)
        )
    else:  # 3.x: the `ok` of a queued move is asked for again, then M2200 is polled
        assert counters.retries >= 1 and _asked(rig, mark, "M2200")


def test_moves_3x_polls_until_the_arm_says_twice_that_it_stopped(rigs) -> None:
    rig = rigs("3.x", connect=False, scripted=ScriptedFaults())
    session = _session(rig)
    try:
        session.reconnect()
        moves = V3MoveConfirmation(session, move_timeout_s=6.0, move_margin_s=1.5, arrival_tolerance_mm=1.0)
        rig.emulator.faults.rewrite_reply["M2200"] = [replace_text("V1", "V0")]  # "stopped" once while moving
        target = np.array([200.0, 0.0, 110.0])
        assert np.linalg.norm(_move(moves, target, speed=40.0) - target) < 1.0
        assert np.linalg.norm(rig.twin.position_mm() - target) < 1.0
    finally:
        session.channel.shutdown(session.channel.link, "test over")


def test_moves_halt_says_stop_in_the_dialects_words(moves_rig, dialect: str) -> None:
    rig, session, moves = moves_rig
    mark = len(rig.received)
    moves.halt()
    expected = ["M2000"] if dialect == "3.x" else ["S1000 V0", "S1100"]
    assert [line.split(" ", 1)[1] for line in rig.received_since(mark)] == expected
    assert session.v3_commanded is None and not session.motion_unsettled


def test_moves_a_stop_before_the_send_writes_no_move(moves_rig) -> None:
    rig, _, moves = moves_rig
    target = np.array([215.0, 20.0, 130.0])
    generation = moves.channel.stop_generation
    moves.channel.count_stop()
    mark = len(rig.received)
    command = wire.build_command("G0", X=target[0], Y=target[1], Z=target[2], F=100.0)
    with pytest.raises(MoveInterrupted):
        moves.execute(target, command, generation)
    assert not _asked(rig, mark, "G0")
    np.testing.assert_allclose(rig.twin.position_mm(), HOME, atol=1.0)


def test_moves_3x_a_path_through_the_base_is_refused_before_sending(rigs) -> None:
    rig = rigs("3.x", connect=False, scripted=ScriptedFaults(), time_scale=3.0)
    session = _session(rig)
    try:
        session.reconnect()
        moves = V3MoveConfirmation(session, move_timeout_s=6.0, move_margin_s=1.5, arrival_tolerance_mm=1.0)
        side = np.array([60.0, 150.0, 120.0])
        moves.check_path(side)  # from the start pose the path keeps clear of the base
        _move(moves, side, speed=160.0)
        mark = len(rig.received)
        with pytest.raises(ArmRefused, match="within .* of the base axis"):
            moves.check_path(np.array([60.0, -150.0, 120.0]))
        assert session.counters.refusals == 1 and not rig.received_since(mark)  # the last target was known
        np.testing.assert_allclose(session.v3_commanded, side)
    finally:
        session.channel.shutdown(session.channel.link, "test over")

