"""ArmSupervisor without ROS: every refusal, the clipping, the path checks, the watchdog, the pump timer and
the latch."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from uarm.backend import ArmRefused
from uarm.kinematics import is_reachable
from uarm.safety import load_safety_geometry
from uarm.supervisor import ArmSupervisor, LatchedRefusal, SupervisorLimits

HOME = np.array([0.20, 0.0, 0.13])


class FakeClock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


@pytest.fixture()
def clock() -> FakeClock:
    return FakeClock()


@pytest.fixture()
def sup(clock) -> ArmSupervisor:
    return ArmSupervisor(load_safety_geometry(), SupervisorLimits(max_step_m=0.015, watchdog_timeout_s=1.0,
                                                                  stale_move_s=2.0, pump_max_on_s=30.0),
                         reachable=lambda xyz_mm: is_reachable(xyz_mm, "4.x"), clock=clock)


@pytest.mark.parametrize("bad", [(math.nan, 0, 0), (0, math.inf, 0), (0, 0, -math.inf)])
def test_non_finite_commands_are_refused(sup, bad):
    for kind in ("move", "goal"):
        with pytest.raises(ArmRefused, match="non-finite"):
            sup.plan(kind, bad, HOME)


@pytest.mark.parametrize("bad", ["abc", (0.0, 0.0), (0.0, 0.0, 0.0, 0.0), ("0.1", 0.0, 0.0), (True, 0.0, 0.0),
                                 None, 3.0])
def test_commands_that_are_not_three_real_numbers_are_refused(sup, bad):
    with pytest.raises(ArmRefused, match="not three"):
        sup.plan("move", bad, HOME)


def test_unknown_kind_is_refused(sup):
    with pytest.raises(ArmRefused, match="unknown command kind"):
        sup.plan("jump", (0, 0, 0), HOME)


def test_oversized_relative_move_is_refused(sup):
    with pytest.raises(ArmRefused, match="exceeds max_step_m"):
        sup.plan("move", (0.02, 0.0, 0.0), HOME)


def test_relative_move_needs_a_known_position(sup):
    with pytest.raises(ArmRefused, match="position is unknown"):
        sup.plan("move", (0.01, 0.0, 0.0), None)


def test_relative_moves_are_added_to_the_commanded_target_and_clipped_into_the_move_box(sup):
    box = sup.geometry.move_box()
    target = sup.plan("move", (0.0, 0.0, 0.01), HOME, commanded_m=np.array([0.2, 0.0, box.high[2]]))
    assert target[2] == pytest.approx(box.high[2])  # clipped at the ceiling
    assert sup.counts["clipped"] == 1
    inside = sup.plan("move", (0.01, -0.005, 0.0), HOME)
    assert np.allclose(inside, HOME + [0.01, -0.005, 0.0])


def test_goal_outside_the_workspace_is_refused(sup):
    with pytest.raises(ArmRefused, match="outside the workspace"):
        sup.plan("goal", (0.5, 0.0, 0.1), HOME)


def test_goal_the_arm_cannot_reach_is_refused(clock):
    sup = ArmSupervisor(load_safety_geometry(), reachable=lambda xyz_mm: False, clock=clock)
    with pytest.raises(ArmRefused, match="not reachable"):
        sup.plan("goal", (0.2, 0.0, 0.1), HOME)


def test_goal_below_the_table_floor_is_refused(sup):
    geometry = sup.geometry
    # The workspace reaches down to the table, the floor is min_tool_height_m above it.
    with pytest.raises(ArmRefused, match="below the table floor"):
        sup.plan("goal", (0.2, 0.0, geometry.table_z_m + geometry.min_tool_height_m / 2), HOME)


def test_keep_out_volumes_refuse_targets_and_paths(tmp_path, clock):
    site = tmp_path / "site.yaml"
    site.write_text("keep_out:\n  bracket: {low: [0.19, -0.02, 0.05], high: [0.21, 0.02, 0.09]}\n")
    sup = ArmSupervisor(load_safety_geometry(site), clock=clock)
    with pytest.raises(ArmRefused, match="keep-out volume 'bracket'"):
        sup.plan("goal", (0.2, 0.0, 0.07), HOME)
    # Both ends are clear, but the path between them runs through the bracket.
    with pytest.raises(ArmRefused, match="path to .* refused at .*keep-out volume 'bracket'"):
        sup.plan("goal", (0.2, 0.0, 0.03), HOME)
    assert np.allclose(sup.plan("goal", (0.25, 0.05, 0.03), np.array([0.25, 0.05, 0.13])), (0.25, 0.05, 0.03))


def test_the_joint_interpolated_path_is_checked_not_only_its_end(tmp_path, clock):
    """A G0 between two points at the same height sags in between (joint interpolation): the samples find it."""
    site = tmp_path / "site.yaml"
    site.write_text("table_z_m: -0.02\nmin_tool_height_m: 0.01\n")
    sup = ArmSupervisor(load_safety_geometry(site), clock=clock)
    start, end = np.array([0.11, 0.0, 0.0]), np.array([0.30, 0.0, 0.0])  # 20 mm above this table
    points = sup.path_points(start, end)
    assert len(points) > 10 and np.allclose(points[0], start) and np.allclose(points[-1], end)
    assert points[:, 2].min() < -0.02 + 0.01, "this pair was chosen because its joint path dips below the floor"
    sup.check_path(None, end)  # the end alone is fine
    sup.check_path(None, start)
    with pytest.raises(ArmRefused, match="below the table floor"):
        sup.check_path(start, end)


def test_a_path_inside_the_workspace_may_not_leave_it_but_a_path_from_outside_may_come_in(sup):
    start, end = np.array([0.11, 0.19, 0.02]), np.array([0.25, 0.19, 0.10])  # both inside, the path bulges out
    with pytest.raises(ArmRefused, match="leaves the workspace"):
        sup.check_path(start, end)
    sup.check_path(np.array([0.33, 0.0, 0.10]), HOME)  # back in from outside (e.g. the pose at power-up)


def test_latch_refuses_every_motion_and_pump_on_until_released(sup):
    assert sup.engage("service /uarm/estop", "operator pressed stop")
    assert not sup.engage("watchdog", "again")  # already engaged: state and reason kept
    for kind, value in (("move", (0.01, 0, 0)), ("goal", tuple(HOME))):
        with pytest.raises(LatchedRefusal) as info:
            sup.plan(kind, value, HOME)
        message = str(info.value)
        assert "EMERGENCY STOP ENGAGED" in message and "operator pressed stop" in message
        assert "service /uarm/estop" in message and "sslrl resume" in message
    with pytest.raises(LatchedRefusal, match="pump on refused: EMERGENCY STOP ENGAGED"):
        sup.check_pump(True)
    sup.check_pump(False)  # pump off is always allowed
    assert sup.status()["latch"] == "engaged" and sup.status()["latch_reason"] == "operator pressed stop"
    assert sup.counts["refused_latched"] == 3
    assert sup.release("cli sslrl resume")
    assert not sup.release("cli sslrl resume")
    assert np.allclose(sup.plan("goal", tuple(HOME), HOME), HOME)
    sup.check_pump(True)
    assert sup.status()["latch"] == "released" and sup.latch.count == 1


def test_latch_refuses_even_a_malformed_command_as_latched(sup):
    sup.engage("launcher", "key s")
    with pytest.raises(LatchedRefusal):
        sup.plan("move", (math.nan, 0, 0), HOME)


def test_pump_request_must_be_boolean(sup):
    with pytest.raises(ArmRefused, match="not a boolean"):
        sup.check_pump("yes")


def test_stale_relative_moves_are_dropped_goals_are_not(sup, clock):
    received = clock.t
    clock.t += 1.5
    assert not sup.is_stale("move", received)
    clock.t += 1.0
    assert sup.is_stale("move", received)
    assert not sup.is_stale("goal", received)
    assert sup.counts["dropped_stale"] == 1


def test_watchdog_stops_each_stale_move_once_never_a_flood(sup, clock):
    move_a, move_b = object(), object()
    sup.note_command()
    assert not sup.watchdog_should_stop(move_a, "move")
    clock.t += 1.1
    assert sup.watchdog_should_stop(move_a, "move")
    for _ in range(200):  # the 50 ms watchdog timer keeps asking while the move waits on a lost reply
        clock.t += 0.05
        assert not sup.watchdog_should_stop(move_a, "move")
    assert sup.watchdog_should_stop(move_b, "move")  # a new stale move gets its own single stop
    assert not sup.watchdog_should_stop(None, None)
    assert not sup.watchdog_should_stop(object(), "goal")  # absolute goals are routines' long moves
    assert sup.counts["watchdog_stops"] == 2


def test_a_silent_learner_is_noticed_once_per_silence_after_its_relative_moves(sup, clock):
    assert sup.watchdog_silence(None) is None  # nothing sent yet: nothing to notice
    sup.note_command("move")
    clock.t += 1.5
    assert sup.watchdog_silence(None) is None  # within 2 watchdog bounds (a late step, an episode's end)
    clock.t += 0.6
    assert sup.watchdog_silence(object()) is None  # a move still runs: the watchdog's stop is for it
    assert sup.watchdog_silence(None) == pytest.approx(2.1)
    clock.t += 5.0
    assert sup.watchdog_silence(None) is None  # once per silence, never a flood
    sup.note_command("goal")  # a routine's absolute goals are not the learner's cycle
    clock.t += 5.0
    assert sup.watchdog_silence(None) is None
    sup.note_command("move")
    clock.t += 1.1
    assert sup.watchdog_should_stop(object(), "move")
    clock.t += 2.0
    assert sup.watchdog_silence(None) is None  # the stop already said it
    assert sup.counts["watchdog_silences"] == 1 and sup.status()["watchdog_silences"] == "1"


def test_pump_on_time_limit_fires_once(sup, clock):
    sup.note_pump(True)
    clock.t += 29.0
    assert not sup.pump_overdue()
    clock.t += 2.0
    assert sup.pump_overdue()
    assert not sup.pump_overdue()
    sup.note_pump(False)
    assert not sup.pump_overdue()


def test_limits_are_validated():
    with pytest.raises(ValueError, match="max_step_m"):
        SupervisorLimits(max_step_m=0.5)
    with pytest.raises(ValueError, match="pump_max_on_s"):
        SupervisorLimits(pump_max_on_s=-1)


def test_uarm_and_the_driver_node_do_not_load_mujoco():
    code = ("import sys, ros_nodes.driver_node, uarm.supervisor, uarm.safety; "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('mujoco', 'sim_twin', 'torch')]; "
            "print(bad); sys.exit(1 if bad else 0)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stdout + done.stderr
