"""`SerialArmBackend` against the serial emulator (MuJoCo twin behind a pseudo-terminal), both dialects.

Every test talks the real wire protocol through pyserial; faults are injected by the emulator (or, for
deterministic junk, by a stand-in for its injector) and must be observed in `health()`.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from sim_twin.serial_faults import FaultConfig
from tests.uarm.helpers import JunkInjector, Rig, ScriptedFaults, cut_to, replace_text, wait_until
from uarm import serial_client as uarm_serial
from uarm.backend import ArmError, ArmRefused
from uarm.serial_client import MoveInterrupted, SerialArmBackend

HOME = np.array([200.0, 0.0, 150.0])  # the twin's start pose


# ---------------------------------------------------------------------------------------------- connect
def test_connect_detects_the_dialect_and_initialises(rig: Rig, dialect: str) -> None:
    health = rig.backend.health()
    assert health["dialect"] == dialect and health["state"] == "ready" and health["connected"] == "true"
    assert health["firmware"].startswith("V3." if dialect == "3.x" else "V4.")
    firmware = rig.emulator.firmware
    assert firmware.report_interval_s == pytest.approx(rig.backend.report_interval_s)  # M2120
    assert firmware.stop_events and all(firmware.motors_attached)  # M2122 V1, M17
    assert rig.received[0].endswith("P2203")  # the first thing asked is the firmware version
    np.testing.assert_allclose(rig.backend.position_mm(), HOME, atol=0.5)


def test_a_configured_dialect_that_the_firmware_contradicts_fails_clearly(rigs, dialect: str) -> None:
    other = "4.x" if dialect == "3.x" else "3.x"
    rig = rigs(dialect, connect=False, dialect=other, reconnect_attempts=1)
    with pytest.raises(ArmError, match=f"dialect='{other}' was configured"):
        rig.backend.connect()


def test_an_absent_port_is_named_with_what_to_check(tmp_path: Path) -> None:
    path = tmp_path / "ttyUSB-missing"
    backend = SerialArmBackend(str(path), reconnect_attempts=2, reconnect_backoff_s=0.01)
    with pytest.raises(ArmError, match="cannot open the serial port") as raised:
        backend.connect()
    assert str(path) in str(raised.value) and "after 2 attempt" in str(raised.value)
    assert backend.health()["state"] == "disconnected"
    backend.close()  # never raises on a port that never opened


def test_a_board_that_never_becomes_ready_times_out_naming_the_port(rigs) -> None:
    rig = rigs("4.x", connect=False, boot_delay_s=2.0, boot_timeout_s=0.2, command_timeout_s=0.2, reconnect_attempts=1)
    with pytest.raises(ArmError, match="no ready line") as raised:
        rig.backend.connect()
    assert rig.emulator.device_path in str(raised.value) and "boot_timeout_s" in str(raised.value)


def test_calls_before_connect_raise_and_stop_close_are_harmless() -> None:
    backend = SerialArmBackend("/dev/null-uarm")
    with pytest.raises(ArmError, match="call connect"):
        backend.position_mm()
    backend.stop()
    backend.close()
    assert not backend.is_reachable(np.array([-10.0, 0.0, 100.0]))
    assert backend.is_reachable(np.array([200.0, 0.0, 100.0]))


# ---------------------------------------------------------------------------------------------- moves
def test_move_reaches_the_target_and_returns_the_measured_pose(rig: Rig, dialect: str) -> None:
    target = np.array([215.0, 12.0, 135.0])
    mark = len(rig.received)
    measured = rig.backend.move_to(target, 120.0)
    assert np.linalg.norm(measured - target) < 1.0
    assert np.linalg.norm(rig.twin.position_mm() - target) < 1.0
    assert np.linalg.norm(measured - rig.twin.position_mm()) < 0.5
    sent = rig.received_since(mark)
    assert sum(" G0 " in f" {line} " for line in sent) == 1
    if dialect == "3.x":
        # P2220 would echo the commanded target on 3.x; completion by M2200, pose from the @3 reports.
        assert any(line.endswith("M2200") for line in sent)
        assert not any(line.endswith("P2220") for line in sent)
    assert rig.count("moves") == 1 and rig.count("timeouts") == 0


@pytest.mark.parametrize(
    ("target", "rule"),
    [((-50.0, 0.0, 100.0), "x < 0"), ((420.0, 0.0, 100.0), "span"), ((220.0, 0.0, 190.0), "unreachable")],
)
def test_an_unreachable_target_is_refused_before_anything_is_written(
    rig: Rig, target: tuple[float, float, float], rule: str
) -> None:
    commanded = rig.twin.commanded_target_mm()
    mark = len(rig.received)
    assert not rig.backend.is_reachable(np.array(target))
    with pytest.raises(ArmRefused, match=rule):
        rig.backend.move_to(np.array(target), 100.0)
    assert rig.received_since(mark) == []  # not a single byte reached the firmware
    np.testing.assert_allclose(rig.twin.commanded_target_mm(), commanded)
    assert rig.count("refusals") == 1 and rig.count("firmware_refusals") == 0


def test_a_firmware_refusal_is_refused_never_success(rig: Rig, monkeypatch: pytest.MonkeyPatch) -> None:
    # Pretend the host's check disagrees with the firmware's (as at the workspace boundary).
    monkeypatch.setattr(uarm_serial, "check_reachable", lambda *args, **kwargs: None)
    mark = len(rig.received)
    with pytest.raises(ArmRefused, match="firmware .* refused the move .*E22"):
        rig.backend.move_to(np.array([420.0, 0.0, 100.0]), 100.0)
    assert any(" G0 X420.00" in f" {line}" for line in rig.received_since(mark))
    assert rig.count("firmware_refusals") == 1
    target = np.array([205.0, 5.0, 145.0])  # the refusal left no reply behind to confuse the next move
    assert np.linalg.norm(rig.backend.move_to(target, 120.0) - target) < 1.0


def test_the_pump_holds_the_cube_placed_under_the_tip(rigs, dialect: str) -> None:
    rig = rigs(dialect, cube_xy_mm=(210.0, 0.0))
    backend = rig.backend
    top = rig.twin.cube_position_mm()[2] + rig.twin.cube_size_mm / 2.0
    backend.move_to(np.array([210.0, 0.0, top + 15.0]), 150.0)
    assert backend.pump_status() == 0
    backend.set_pump(True)
    assert backend.pump_status() == 1  # on, nothing held
    backend.move_to(np.array([210.0, 0.0, top - 0.5]), 40.0)
    wait_until(lambda: backend.pump_status() == 2, 2.0, "pump status 2 (grabbing)")
    wait_until(lambda: backend.health()["tip_switch"] == "pressed", 2.0, "@6 tip switch event")
    cube_z = rig.twin.cube_position_mm()[2]
    backend.move_to(np.array([210.0, 0.0, top + 20.0]), 80.0)
    assert backend.pump_status() == 2
    assert rig.twin.cube_position_mm()[2] > cube_z + 10.0  # the cube came up with the cup
    backend.set_pump(False)
    assert backend.pump_status() == 0



def _start_slow_move_down(rig: Rig) -> tuple[dict[str, object], threading.Thread]:
    """A 4 s move in another thread, returned once the arm is seen moving; its result or error lands in the dict."""
    outcome: dict[str, object] = {}

    def slow_move() -> None:
        try:
            outcome["result"] = rig.backend.move_to(np.array([200.0, 0.0, 90.0]), 15.0)  # about 4 s
        except Exception as exc:  # collected for the assertions in the test thread
            outcome["error"] = exc

    mover = threading.Thread(target=slow_move)
    mover.start()
    wait_until(lambda: rig.twin.position_mm()[2] < HOME[2] - 3.0, 3.0, "the arm to start moving down")
    return outcome, mover


def test_stop_interrupts_a_slow_move_from_another_thread(rig: Rig) -> None:
    outcome, mover = _start_slow_move_down(rig)
    started = time.monotonic()
    rig.backend.stop()
    mover.join(timeout=3.0)
    assert not mover.is_alive() and time.monotonic() - started < 1.5
    error = outcome.get("error")
    assert isinstance(error, MoveInterrupted), outcome
    assert error.position_mm is not None and error.position_mm[2] > 100.0
    wait_until(lambda: not rig.emulator.firmware.is_moving(), 2.0, "the arm to be still")
    assert rig.twin.position_mm()[2] > 100.0  # it stopped well short of the target
    assert rig.count("interrupted_moves") == 1 and rig.count("stops") == 1
    target = np.array([205.0, 0.0, 140.0])  # motion is not left suspended (4.x) or queued (3.x)
    assert np.linalg.norm(rig.backend.move_to(target, 120.0) - target) < 1.0


# ---------------------------------------------------------------------------------------------- faults
def test_dropped_lines_and_missing_replies_time_out_then_the_next_command_works(rig: Rig) -> None:
    faults = rig.emulator.faults
    faults.config = FaultConfig(drop_rate=1.0)
    with pytest.raises(ArmError, match="no reply to .*P2231"):
        rig.backend.pump_status()
    faults.config = FaultConfig()
    assert rig.backend.pump_status() == 0

    faults.config = FaultConfig(no_reply_rate=1.0)
    with pytest.raises(ArmError, match="no reply to .*M2231 V1"):
        rig.backend.set_pump(True)
    faults.config = FaultConfig()
    assert rig.backend.pump_status() == 1  # the command ran; only its reply was lost
    assert rig.count("timeouts") == 2 and faults.counts["dropped"] >= 1
    # Unanswered, a command is asked again (under new ids) until command_timeout_s: each ask ran, each reply was lost.
    asked = sum(line.endswith("M2231 V1") for line in rig.received)
    assert asked >= 2 and faults.counts["reply_lost"] == asked and rig.count("retries") >= asked - 1


@pytest.mark.slow
def test_a_move_whose_reply_is_lost_fails_and_the_next_move_is_not_queued_behind_it(rigs, dialect: str) -> None:
    rig = rigs(dialect, move_timeout_s=1.0)
    rig.emulator.faults.config = FaultConfig(no_reply_rate=1.0)
    # Every reply lost: neither the move's own reply nor any position reading (4.x) confirms it.
    with pytest.raises(ArmError, match="no reply to .*(G0|P2220)"):
        rig.backend.move_to(np.array([210.0, 0.0, 140.0]), 150.0)
    rig.emulator.faults.config = FaultConfig()
    mark = len(rig.received)
    target = np.array([200.0, 10.0, 145.0])
    assert np.linalg.norm(rig.backend.move_to(target, 150.0) - target) < 1.0
    sent = rig.received_since(mark)
    stop = "M2000" if dialect == "3.x" else "S1100"
    first_move = next(i for i, line in enumerate(sent) if " G0 " in f" {line} ")
    assert any(line.endswith(stop) for line in sent[:first_move])  # unsettled motion was stopped first


def test_duplicated_replies_are_ignored(rig: Rig) -> None:
    rig.emulator.faults.config = FaultConfig(duplicate_rate=1.0)
    backend = rig.backend
    assert backend.pump_status() == 0
    backend.set_pump(True)
    assert backend.pump_status() == 1
    target = np.array([210.0, -8.0, 140.0])
    assert np.linalg.norm(backend.move_to(target, 150.0) - target) < 1.0
    assert np.linalg.norm(backend.position_mm() - target) < 1.0
    backend.set_pump(False)
    assert backend.pump_status() == 0
    assert rig.count("duplicate_replies") >= 5
    assert rig.count("timeouts") == 0 and rig.count("late_replies") == 0


def test_junk_before_replies_and_between_lines_is_tolerated(rig: Rig) -> None:
    rig.emulator.faults = JunkInjector()
    backend = rig.backend
    assert backend.pump_status() == 0
    target = np.array([212.0, 6.0, 138.0])
    assert np.linalg.norm(backend.move_to(target, 150.0) - target) < 1.0
    assert np.linalg.norm(backend.position_mm() - target) < 1.0
    assert rig.count("junk_lines") >= 1 and rig.count("timeouts") == 0 and rig.count("garbled_lines") == 0


def test_randomly_garbled_lines_never_give_a_wrong_answer(rig: Rig) -> None:
    rig.emulator.faults.config = FaultConfig(garble_rate=0.5)
    outcomes = []
    for _ in range(10):
        try:
            outcomes.append(rig.backend.pump_status())
        except ArmError as exc:
            outcomes.append(type(exc))
    assert set(outcomes) <= {0, ArmError}, outcomes
    rig.emulator.faults.config = FaultConfig()
    assert rig.emulator.faults.counts["garbled"] >= 1
    assert rig.count("garbled_lines") + rig.count("junk_lines") + rig.count("timeouts") >= 1
    assert rig.backend.pump_status() == 0
    np.testing.assert_allclose(rig.backend.position_mm(), HOME, atol=0.5)


def test_a_board_reset_mid_session_is_detected_and_reinitialised(rig: Rig, dialect: str) -> None:
    backend, firmware = rig.backend, rig.emulator.firmware
    backend.set_pump(True)
    rig.emulator.inject_board_reset()
    wait_until(lambda: rig.count("board_resets") == 1, 3.0, "the reset to be seen")
    assert not rig.twin.suction.pump_on and firmware.report_interval_s is None  # the reset cleared both
    np.testing.assert_allclose(backend.position_mm(), HOME, atol=0.5)  # re-initialises first
    assert backend.health()["state"] == "ready" and rig.count("board_resets") == 1
    assert firmware.report_interval_s == pytest.approx(backend.report_interval_s) and firmware.stop_events
    assert all(firmware.motors_attached) and backend.pump_status() == 1  # pump state re-applied

    # A reset in the middle of a move fails that move; the next one works.
    outcome: dict[str, object] = {}

    def slow_move() -> None:
        try:
            outcome["result"] = backend.move_to(np.array([200.0, 0.0, 100.0]), 20.0)
        except Exception as exc:  # collected for the assertions in the test thread
            outcome["error"] = exc

    mover = threading.Thread(target=slow_move)
    mover.start()
    wait_until(lambda: rig.twin.position_mm()[2] < HOME[2] - 3.0, 3.0, "the arm to start moving")
    rig.emulator.inject_board_reset()
    mover.join(timeout=3.0)
    assert not mover.is_alive() and isinstance(outcome.get("error"), ArmError), outcome
    wait_until(lambda: rig.count("board_resets") == 2, 3.0, "the second reset to be seen")
    target = np.array([205.0, 0.0, 130.0])
    assert np.linalg.norm(backend.move_to(target, 150.0) - target) < 1.0
    assert rig.count("board_resets") == 2


def test_a_vanished_port_raises_then_reconnects_behind_the_symlink(
    rigs: Callable[..., Rig], dialect: str, tmp_path: Path
) -> None:
    link = tmp_path / "ttyUARM"
    rig = rigs(dialect, link=link)
    backend = rig.backend
    rig.emulator.inject_port_vanish(0.2)
    wait_until(lambda: backend.health()["connected"] == "false", 3.0, "the link loss to be noticed")
    with pytest.raises(ArmError, match="serial link lost"):
        backend.pump_status()  # the fault is reported once ...
    wait_until(lambda: rig.emulator.generation == 2, 3.0, "the emulator's new pty")
    assert backend.pump_status() == 0  # ... and the next call re-opens the same path
    health = backend.health()
    assert health["reconnects"] == "1" and health["link_faults"] == "1" and health["dialect"] == dialect
    target = np.array([210.0, 5.0, 140.0])
    assert np.linalg.norm(backend.move_to(target, 150.0) - target) < 1.0

    # Vanishing in the middle of a move fails that move itself; the next call reconnects.
    outcome: dict[str, object] = {}

    def slow_move() -> None:
        try:
            outcome["result"] = backend.move_to(np.array([210.0, 5.0, 100.0]), 20.0)
        except Exception as exc:  # collected for the assertions in the test thread
            outcome["error"] = exc

    mover = threading.Thread(target=slow_move)
    mover.start()
    wait_until(lambda: rig.twin.position_mm()[2] < 137.0, 3.0, "the arm to start moving")
    rig.emulator.inject_port_vanish(0.2)
    mover.join(timeout=3.0)
    error = outcome.get("error")
    assert not mover.is_alive() and isinstance(error, ArmError) and "serial link lost" in str(error), outcome
    wait_until(lambda: rig.emulator.generation == 3, 3.0, "the emulator's third pty")
    # The reset of the new port stopped the arm part-way down its (joint-space, so slightly curved) path: the
    # pose read after reconnecting is where it really is.
    pose = backend.position_mm()
    with rig.emulator._twin_lock:
        np.testing.assert_allclose(pose, rig.twin.position_mm(), atol=0.5)
    np.testing.assert_allclose(pose[:2], target[:2], atol=2.0)
    assert rig.count("reconnects") == 2 and rig.count("link_faults") == 2

    rig.emulator.inject_port_vanish(5.0)
    wait_until(lambda: backend.health()["connected"] == "false", 3.0, "the second link loss")
    backend.stop()  # the watchdog may call it now: it never raises, the failure is counted
    assert rig.count("stop_failures") == 1 and "stop not delivered" in backend.health()["last_error"]
    backend.close()  # pump off / stop are skipped on a dead port; never raises
    assert backend.health()["state"] == "closed"


# ---------------------------------------------------------------------------------------------- a bad line
def _walk(start: np.ndarray, count: int) -> list[np.ndarray]:
    """Reachable targets 25-40 mm apart, in free space above the cube."""
    rng = np.random.default_rng(7)
    targets, here = [], start.copy()
    while len(targets) < count:
        step = rng.normal(size=3)
        step *= rng.uniform(25.0, 40.0) / np.linalg.norm(step)
        target = np.round(here + step, 2)
        if np.all(target >= (170.0, -60.0, 80.0)) and np.all(target <= (250.0, 60.0, 150.0)):
            targets.append(target)
            here = target
    return targets


LINE_FAULTS = {
    "lost replies": FaultConfig(drop_rate=0.15),
    "truncated": FaultConfig(garble_rate=0.2, garble_kinds=("truncate",)),
    "changed digits": FaultConfig(garble_rate=0.2, garble_kinds=("digit",)),
    "junk": FaultConfig(garble_rate=0.2, garble_kinds=("bytes", "noise")),
    "lost before the board": FaultConfig(command_loss_rate=0.15),
    "lost after the board": FaultConfig(no_reply_rate=0.15),
    "duplicated": FaultConfig(duplicate_rate=0.3),
    "bursts": FaultConfig(burst_rate=0.03, burst_lines=4),
}


@pytest.mark.slow
@pytest.mark.parametrize("fault", list(LINE_FAULTS))
def test_each_line_fault_moves_complete_and_no_wrong_position_is_reported(rigs, dialect: str, fault: str) -> None:
    rig = rigs(dialect, faults=LINE_FAULTS[fault], seed=1, time_scale=3.0, command_timeout_s=1.5, retry_interval_s=0.15)
    completed, wrong = 0, []
    for target in _walk(HOME, 6):
        try:
            reported = rig.backend.move_to(target, 150.0)
        except ArmError:
            continue
        with rig.emulator._twin_lock:
            true_tip = rig.twin.position_mm().copy()
        if np.linalg.norm(reported - true_tip) > 1.0:
            wrong.append((reported, true_tip))
        completed += np.linalg.norm(true_tip - target) < 1.0
    assert wrong == []  # the hard requirement: a reported position is the arm's position
    assert completed >= 5, rig.backend.health()
    assert sum(rig.emulator.faults.counts.values()) > 0  # the line really was bad


def test_a_truncated_or_digit_changed_position_is_asked_again_never_used(rigs) -> None:
    scripted = ScriptedFaults()
    rig = rigs("4.x", scripted=scripted)
    true_tip = rig.twin.position_mm().copy()
    # `$n ok X200.0000 Y0.0000 Z150.0000` cut to `... Z15`: a well-formed number 135 mm off.
    scripted.rewrite_reply["P2220"] = [cut_to(" Z15"), replace_text("X200.", "X260.")]
    mark = len(rig.received)
    for _ in range(2):
        np.testing.assert_allclose(rig.backend.position_mm(), true_tip, atol=0.05)
    assert sum(line.endswith("P2220") for line in rig.received_since(mark)) >= 4  # both bad replies re-asked
    assert rig.count("garbled_lines") == 1 and rig.count("disagreeing_readings") == 0


def test_a_cut_3x_position_report_is_never_a_position(rigs) -> None:
    rig = rigs("3.x", command_timeout_s=1.5, retry_interval_s=0.15)
    target = np.array([210.0, 10.0, 140.0])
    scripted = ScriptedFaults(FaultConfig(garble_rate=0.5, garble_kinds=("truncate", "digit")), seed=3)
    rig.emulator.faults = scripted  # reports (`@3`) are cut or changed half the time
    for _ in range(3):
        reported = rig.backend.move_to(target, 150.0)
        with rig.emulator._twin_lock:
            assert np.linalg.norm(reported - rig.twin.position_mm()) < 1.0
        np.testing.assert_allclose(rig.backend.position_mm(), target, atol=1.0)
        target = target + np.array([0.0, -10.0, -5.0])
    assert scripted.counts["truncated"] > 0 and scripted.counts["digit_changed"] > 0


def test_4x_a_move_lost_before_the_board_is_sent_again(rigs) -> None:
    scripted = ScriptedFaults()
    rig = rigs("4.x", scripted=scripted)
    scripted.lose_before["G0 "] = 1
    target = np.array([215.0, 20.0, 130.0])
    mark, started = len(rig.received), time.monotonic()
    assert np.linalg.norm(rig.backend.move_to(target, 150.0) - target) < 1.0
    own_time = float(np.linalg.norm(target - HOME)) / 150.0
    assert time.monotonic() - started < own_time + 2.0
    assert sum(" G0 " in f" {line} " for line in rig.received_since(mark)) == 1  # the first never arrived
    assert rig.count("lost_moves_resent") == 1 and scripted.counts["command_lost"] == 1


def test_4x_a_move_whose_reply_is_lost_after_it_ran_is_confirmed_from_the_encoders(rigs) -> None:
    scripted = ScriptedFaults()
    rig = rigs("4.x", scripted=scripted)
    scripted.lose_reply["G0 "] = 1
    target = np.array([215.0, -20.0, 130.0])
    mark, started = len(rig.received), time.monotonic()
    assert np.linalg.norm(rig.backend.move_to(target, 150.0) - target) < 1.0
    own_time = float(np.linalg.norm(target - HOME)) / 150.0
    assert time.monotonic() - started < own_time + 2.0  # not a full move timeout
    assert sum(" G0 " in f" {line} " for line in rig.received_since(mark)) == 1  # it ran: not sent again
    assert rig.count("moves_confirmed_by_polling") == 1 and rig.count("lost_moves_resent") == 0
    assert scripted.counts["reply_lost"] == 1


@pytest.mark.parametrize("where", ["before", "after"])
def test_3x_a_lost_move_reply_or_command_is_asked_again(rigs, where: str) -> None:
    scripted = ScriptedFaults()
    rig = rigs("3.x", scripted=scripted)
    (scripted.lose_before if where == "before" else scripted.lose_reply)["G0 "] = 1
    target = np.array([215.0, 20.0, 130.0])
    mark = len(rig.received)
    assert np.linalg.norm(rig.backend.move_to(target, 150.0) - target) < 1.0
    moves = sum(" G0 " in f" {line} " for line in rig.received_since(mark))
    assert moves == (1 if where == "before" else 2)  # an absolute move asked twice is still one move
    assert rig.count("retries") >= 1


def test_3x_lost_and_corrupted_is_it_moving_polls_do_not_fail_the_move(rigs) -> None:
    scripted = ScriptedFaults()
    rig = rigs("3.x", scripted=scripted, retry_interval_s=0.1)
    scripted.lose_reply["M2200"] = 3
    scripted.rewrite_reply["M2200"] = [replace_text("V1", "V0"), cut_to(" ok")]  # "stopped" while moving; cut
    target = np.array([200.0, 0.0, 100.0])  # 50 mm at 40 mm/s: many polls while it moves
    mark, started = len(rig.received), time.monotonic()
    assert np.linalg.norm(rig.backend.move_to(target, 40.0) - target) < 1.0
    assert time.monotonic() - started < 50.0 / 40.0 + 2.0
    assert rig.count("stops") == 0 and not any(line.endswith("M2000") for line in rig.received_since(mark))
    assert scripted.counts["reply_lost"] == 3 and scripted.rewrite_reply["M2200"] == []
    assert rig.count("garbled_lines") == 1  # the cut reply; the false "stopped" was outvoted by the next poll


# ---------------------------------------------------------------------------------------------- connecting
def test_connect_under_loss_asks_again_on_the_same_port_without_a_reset(rigs, dialect: str) -> None:
    started = time.monotonic()
    rig = rigs(dialect, faults=FaultConfig(drop_rate=0.15), seed=1, command_timeout_s=1.5, retry_interval_s=0.15)
    assert time.monotonic() - started < 5.0
    assert rig.backend.health()["state"] == "ready"
    assert rig.emulator.boots == 1 and rig.count("reconnects") == 0  # the open's own reset, nothing more
    assert rig.emulator.faults.counts["dropped"] > 0


def test_a_lost_ready_line_is_probed_for(rigs, dialect: str) -> None:
    scripted = ScriptedFaults()
    scripted.drop_events["@1"] = 1
    scripted.drop_events["@5 V1"] = 1
    started = time.monotonic()
    rig = rigs(dialect, scripted=scripted)
    assert time.monotonic() - started < 2.0 and rig.backend.health()["state"] == "ready"
    assert rig.emulator.boots == 1 and scripted.counts["dropped"] >= 1


@pytest.mark.slow
def test_reopening_the_port_does_not_reset_the_board_and_state_is_read_again(rigs, dialect: str) -> None:
    rig = rigs(dialect)
    target = np.array([220.0, 15.0, 120.0])
    rig.backend.move_to(target, 150.0)
    rig.backend.close()
    wait_until(lambda: not rig.emulator.connected, 3.0, "the emulator to see the port closed")
    rig.backend.connect()  # HUPCL was cleared: closing left DTR up, so this open raises no DTR edge
    assert rig.emulator.boots == 1 and rig.count("resets_on_open") == 1  # only the very first open reset it
    np.testing.assert_allclose(rig.backend.position_mm(), target, atol=1.0)  # re-read, not assumed
    assert rig.backend.health()["state"] == "ready"


def test_power_after_the_4x_ready_line_does_not_repeat_the_setup_but_a_real_power_cycle_does(rigs) -> None:
    rig = rigs("4.x")
    assert rig.count("power_restored") == 0 and sum(line.endswith("M17") for line in rig.received) == 1
    assert rig.backend.health()["external_power"] == "on"
    rig.backend.move_to(np.array([210.0, 0.0, 140.0]), 150.0)
    assert sum(line.endswith("M17") for line in rig.received) == 1  # `@5 V1` at boot changed nothing
    rig.emulator.inject_power(False)
    wait_until(lambda: rig.backend.health()["external_power"] == "off", 3.0, "@5 V0")
    rig.emulator.inject_power(True)
    wait_until(lambda: rig.count("power_restored") == 1, 3.0, "@5 V1 after a loss")
    target = np.array([205.0, 5.0, 135.0])
    assert np.linalg.norm(rig.backend.move_to(target, 150.0) - target) < 1.0  # motors re-attached first
    assert sum(line.endswith("M17") for line in rig.received) == 2 and rig.count("board_resets") == 0


def test_a_duplicated_ready_line_is_not_a_second_reset(rigs, dialect: str) -> None:
    rig = rigs(dialect, faults=FaultConfig(duplicate_rate=1.0))
    assert rig.backend.health()["state"] == "ready" and rig.count("board_resets") == 0
    assert rig.count("duplicate_lines") >= 1


def test_stop_ends_a_move_whose_reply_is_lost_at_once_and_never_sends_it_again(rigs, dialect: str) -> None:
    scripted = ScriptedFaults()
    rig = rigs(dialect, scripted=scripted)
    scripted.lose_reply["G0 "] = 1
    outcome, mover = _start_slow_move_down(rig)
    mark, started = len(rig.received), time.monotonic()
    rig.backend.stop()
    mover.join(timeout=3.0)
    assert not mover.is_alive() and time.monotonic() - started < 1.5  # not at the move's deadline
    error = outcome.get("error")
    assert isinstance(error, MoveInterrupted) and error.position_mm is not None, outcome
    with rig.emulator._twin_lock:
        np.testing.assert_allclose(error.position_mm, rig.twin.position_mm(), atol=1.0)
    assert not any(" G0 " in f" {line} " for line in rig.received_since(mark))  # a stopped move is not re-sent


# ---------------------------------------------------------------------------------------------- edge cases
def test_4x_a_long_move_lost_and_resent_runs_its_deadline_from_the_resend(rigs) -> None:
    # 60 mm at 40 mm/s (1.5 s) with a 0.8 s margin: the lost send, noticed after the move's own time, and the
    # resend take longer than own time + margin from the first send, while the arm is travelling as it should.
    scripted = ScriptedFaults()
    rig = rigs("4.x", scripted=scripted, move_margin_s=0.8)
    scripted.lose_before["G0 "] = 1
    target = np.array([200.0, 0.0, 90.0])
    started = time.monotonic()
    assert np.linalg.norm(rig.backend.move_to(target, 40.0) - target) < 1.0
    assert time.monotonic() - started > 1.5 + 0.8  # past the first send's deadline: it was not the one that ran
    assert rig.count("lost_moves_resent") == 1 and scripted.counts["command_lost"] == 1


def test_3x_a_late_boot_power_report_is_not_a_board_reset(rigs) -> None:
    # 3.x checks power once a second: its boot's `@5 V1` may come after the board answered the probe and the
    # set-up, even in the middle of the first move. Here the ready line is lost, the probe answers, and the
    # boot's power report arrives during a move.
    scripted = ScriptedFaults()
    scripted.drop_events["@5 V1"] = 1
    rig = rigs("3.x", scripted=scripted, boot_timeout_s=10.0)  # the window in which a boot reports its power
    outcome, mover = _start_slow_move_down(rig)
    rig.emulator.inject_power(True)  # `@5 V1`, power never went away
    mover.join(timeout=8.0)
    assert "result" in outcome, outcome  # not failed by a "board reset"
    assert rig.count("boot_power_reports") == 1
    assert rig.count("board_resets") == 0 and rig.count("power_restored") == 0
    assert sum(line.endswith("M17") for line in rig.received) == 1  # the set-up was not repeated
    # After the boot's report, `@5 V1` without a banner on 3.x is a reset whose banner was lost, as before.
    rig.emulator.inject_power(True)
    wait_until(lambda: rig.count("board_resets") == 1, 3.0, "a second `@5 V1` to count as a reset")


class _LateBootPowerReport(ScriptedFaults):
    """Holds the boot's `@5 V1` back and sends it just before the first reply: a busy host began the set-up
    between the ready line and the power report (4.x prints them back to back)."""

    def __init__(self) -> None:
        super().__init__()
        self.held: bytes | None = None

    def outgoing(self, line: bytes, is_reply: bool) -> list[bytes]:
        if not is_reply and self.held is None and line.startswith(b"@5 V1"):
            self.held = line
            return []
        if is_reply and self.held:
            held, self.held = self.held, b""
            return [held, *super().outgoing(line, is_reply)]
        return super().outgoing(line, is_reply)


def test_a_boot_power_report_after_the_setup_began_is_not_a_reset(rigs, dialect: str) -> None:
    # The flaky failure of the configured-dialect test under load, made deterministic.
    other = "4.x" if dialect == "3.x" else "3.x"
    rig = rigs(dialect, connect=False, scripted=_LateBootPowerReport(), dialect=other, reconnect_attempts=1)
    with pytest.raises(ArmError, match=f"dialect='{other}' was configured"):
        rig.backend.connect()
    assert rig.count("board_resets") == 0
    correct = rigs(dialect, scripted=_LateBootPowerReport(), dialect=dialect, reconnect_attempts=1)
    assert correct.backend.health()["state"] == "ready" and correct.count("board_resets") == 0


def test_a_speed_above_the_firmware_maximum_is_clamped_and_said(rig: Rig, dialect: str) -> None:
    target = np.array([210.0, 10.0, 140.0])
    mark = len(rig.received)
    assert np.linalg.norm(rig.backend.move_to(target, 1e9) - target) < 1.0
    move = next(line for line in rig.received_since(mark) if " G0 " in f" {line} ")
    assert move.endswith("F10000.00" if dialect == "3.x" else "F200.00"), move
    health = rig.backend.health()
    assert health["speeds_clamped"] == "1" and "above firmware" in health["last_error"]
    rig.backend.move_to(HOME, 100.0)
    assert rig.count("speeds_clamped") == 1


def test_the_counters_are_a_dataclass_and_health_reports_each_of_them(rig: Rig) -> None:
    rig.emulator.faults.config = FaultConfig(duplicate_rate=1.0)
    assert rig.backend.pump_status() == 0
    counters = rig.backend.counters()
    assert isinstance(counters, uarm_serial.SerialCounters) and counters.duplicate_replies >= 1
    health = rig.backend.health()  # every counter, by its name; counts only grow (reports keep arriving)
    assert all(int(health[name]) >= value for name, value in vars(counters).items())
    counters.duplicate_replies = -1  # a copy: the client's own counts are untouched
    assert rig.backend.counters().duplicate_replies >= 1
