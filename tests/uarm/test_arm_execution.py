"""`uarm.arm_execution.ArmExecution` without ROS: the queue, generations, cancellation, the stop path and its race
re-stop, the watchdog and the stale checks, driving the real serial client against the emulator on a pty."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from tests.uarm.helpers import Rig, wait_until
from uarm.arm_execution import QUEUE_SIZE, ArmExecution, LiveSettings, Outcome
from uarm.backend import ArmBackend
from uarm.safety import DEFAULT_PATH, load_safety_geometry
from uarm.supervisor import ArmSupervisor, SupervisorLimits

START_M = np.array([0.20, 0.0, 0.15])  # the twin's start pose
LOW_M = (0.20, 0.0, 0.06)  # 90 mm below it: a long move at the slow speed


class Recorder:
    """The execution's reports, kept for the test to read."""

    def __init__(self) -> None:
        self.outcomes: list[Outcome] = []
        self.poses: list[np.ndarray] = []
        self.pump_states: list[int] = []
        self.latch_changes = 0
        self.executed_kinds: list[str] = []
        self.messages: list[str] = []

    def pose(self, position_mm: np.ndarray) -> object:
        self.poses.append(np.asarray(position_mm, float))
        return len(self.poses)  # the stamp

    def pump_status(self, status: int) -> None:
        self.pump_states.append(status)

    def outcome(self, outcome: Outcome) -> None:
        self.outcomes.append(outcome)

    def latch_changed(self) -> None:
        self.latch_changes += 1

    def executed(self, command) -> None:
        self.executed_kinds.append(command.kind)

    def warning(self, message: str) -> None:
        self.messages.append(message)

    def error(self, message: str) -> None:
        self.messages.append(message)

    def wait_outcomes(self, count: int, timeout_s: float = 10.0) -> list[Outcome]:
        wait_until(lambda: len(self.outcomes) >= count, timeout_s, f"{count} outcome(s)")
        return self.outcomes


class Arm:
    def __init__(self, rig: Rig, backend: ArmBackend, limits: SupervisorLimits, **settings: float) -> None:
        self.rig = rig
        self.recorder = Recorder()
        self.supervisor = ArmSupervisor(load_safety_geometry(DEFAULT_PATH), limits, reachable=backend.is_reachable)
        live = {"speed_mm_per_s": 150.0, "pump_timeout_s": 5.0, "pose_rate_hz": 10.0}
        stale_goal_s = settings.pop("stale_goal_s", 20.0)
        self.execution = ArmExecution(backend, self.supervisor, self.recorder, stale_goal_s=stale_goal_s,
                                      settings=LiveSettings(**{**live, **settings}), name="test-arm")
        self.execution.start()

    def reasons(self) -> list[str]:
        return [outcome.reason for outcome in self.recorder.outcomes]


@pytest.fixture()
def arms(rigs: Callable[..., Rig]) -> Iterator[Callable[..., Arm]]:
    made: list[Arm] = []

    def make(limits: SupervisorLimits | None = None, wrap: Callable[[ArmBackend], ArmBackend] | None = None,
             **settings: float) -> Arm:
        rig = rigs("4.x")
        backend = wrap(rig.backend) if wrap is not None else rig.backend
        arm = Arm(rig, backend, limits or SupervisorLimits(), **settings)
        made.append(arm)
        return arm

    yield make
    for arm in made:
        arm.execution.shutdown()


def test_a_goal_runs_and_reports_where_the_arm_arrived(arms) -> None:
    arm = arms()
    target = (0.21, 0.02, 0.12)
    assert arm.execution.submit("goal", target, "stamp-1")
    (outcome,) = arm.recorder.wait_outcomes(1)
    assert outcome.ok and (outcome.reason, outcome.severity, outcome.command.stamp) == ("done", "ok", "stamp-1")
    np.testing.assert_allclose(outcome.reached_mm, np.array(target) * 1000.0, atol=1.0)
    assert outcome.reached_stamp == len(arm.recorder.poses)  # the pose published with the reached stamp
    wait_until(lambda: arm.recorder.executed_kinds == ["goal"], what="the worker saying it ran the goal")


def test_a_stop_interrupts_the_running_move_and_drops_the_queued_ones(arms) -> None:
    arm = arms(speed_mm_per_s=30.0)
    for goal in (LOW_M, (0.21, 0.0, 0.10), (0.22, 0.0, 0.10)):
        arm.execution.submit("goal", goal, None)
    wait_until(lambda: arm.execution._busy_with is not None, what="the first goal running")
    ok, message = arm.execution.stop_now(latch=False, source="test", reason="stop requested")
    assert ok and "2 queued command(s) dropped" in message
    outcomes = arm.recorder.wait_outcomes(3)
    assert sorted(arm.reasons()) == ["interrupted", "stopped", "stopped"]
    interrupted = next(o for o in outcomes if o.reason == "interrupted")
    assert interrupted.severity == "warn" and interrupted.reached_mm is not None
    assert np.linalg.norm(arm.rig.twin.position_mm() - np.array(LOW_M) * 1000.0) > 5.0  # it never got there
    assert all("dropped: stopped by test" in o.message for o in outcomes if o.reason == "stopped")
    arm.execution.submit("goal", (0.21, 0.0, 0.12), None)  # the next generation runs
    assert arm.recorder.wait_outcomes(4)[-1].reason == "done"


def test_an_estop_latches_motion_and_pump_until_released(arms) -> None:
    arm = arms()
    ok, message = arm.execution.stop_now(latch=True, source="test", reason="emergency stop requested")
    assert ok and "pump off" in message and arm.recorder.latch_changes == 1 and arm.execution.faults["estops"] == 1
    assert arm.execution.pump(True)[0] is False
    arm.execution.submit("goal", (0.21, 0.0, 0.12), None)
    (refused,) = arm.recorder.wait_outcomes(1)
    assert refused.reason == "refused" and "EMERGENCY STOP ENGAGED" in refused.message
    assert arm.execution.release("test")[0] and not arm.supervisor.engaged
    ok, message = arm.execution.pump(True)
    assert ok and message.startswith("pump on") and arm.recorder.pump_states[-1] > 0
    arm.execution.submit("goal", (0.21, 0.0, 0.12), None)
    assert arm.recorder.wait_outcomes(2)[-1].reason == "done"


def test_a_goal_and_a_move_that_waited_too_long_are_dropped_as_stale(arms) -> None:
    arm = arms(SupervisorLimits(stale_move_s=0.3, watchdog_timeout_s=30.0), speed_mm_per_s=60.0, stale_goal_s=0.3)
    arm.execution.submit("goal", LOW_M, None)  # 1.5 s: the next two wait longer than their limits behind it
    arm.execution.submit("goal", (0.21, 0.0, 0.10), None)
    arm.execution.submit("move", (0.0, 0.01, 0.0), None)
    arm.recorder.wait_outcomes(3)
    assert arm.reasons() == ["done", "stale", "stale"]
    assert "stale goal: it waited more than 0.3 s" in arm.recorder.outcomes[1].message
    assert arm.supervisor.counts["dropped_stale"] == 1  # relative moves are counted by the supervisor


def test_a_pump_call_stuck_behind_a_move_is_cancelled_and_never_run(arms) -> None:
    arm = arms(speed_mm_per_s=60.0, pump_timeout_s=0.3)
    arm.execution.submit("goal", LOW_M, None)
    wait_until(lambda: arm.execution._busy_with is not None, what="the goal running")
    ok, message = arm.execution.pump(True)
    assert not ok and "cancelled: it will not be executed" in message
    assert arm.recorder.wait_outcomes(1)[0].reason == "done"
    arm.execution.submit("goal", (0.21, 0.0, 0.10), None)  # the cancelled call sat in the queue before this one
    arm.recorder.wait_outcomes(2)
    with arm.rig.emulator._twin_lock:
        assert arm.rig.twin.pump_status() == 0


def test_the_watchdog_stops_a_relative_move_without_fresh_commands(arms) -> None:
    arm = arms(SupervisorLimits(max_step_m=0.05, watchdog_timeout_s=0.3), speed_mm_per_s=20.0)
    arm.execution.submit("move", (0.0, 0.0, -0.05), None)  # 50 mm at 20 mm/s: far longer than the timeout
    (outcome,) = arm.recorder.wait_outcomes(1)
    assert outcome.reason == "interrupted" and arm.supervisor.counts["watchdog_stops"] == 1
    assert any("watchdog: no command" in message for message in arm.recorder.messages)


def test_a_silence_after_relative_moves_is_noticed_once_and_stops_nothing(arms) -> None:
    """A short move done, then no command (a cut link): noticed once, after two watchdog bounds; the arm holds
    still, and nothing is stopped (nothing runs)."""
    arm = arms(SupervisorLimits(watchdog_timeout_s=0.3), speed_mm_per_s=60.0)
    arm.execution.submit("move", (0.0, 0.0, 0.002), None)
    assert arm.recorder.wait_outcomes(1)[0].reason == "done", arm.recorder.messages
    wait_until(lambda: arm.supervisor.counts["watchdog_silences"] == 1, 5.0, "the silence noticed")
    time.sleep(0.7)
    silences = [m for m in arm.recorder.messages if "after the last relative move" in m]
    assert len(silences) == 1 and "the arm holds still" in silences[0], arm.recorder.messages
    assert arm.supervisor.counts["watchdog_stops"] == 0


class _LateMoves:
    """The real backend, with each move held back until a stop was called: the worker took it before the stop,
    and it reaches the arm after it (the race the stopper closes by stopping again)."""

    def __init__(self, backend: ArmBackend) -> None:
        self._backend = backend
        self.stopped = threading.Event()
        self.stops = 0

    def __getattr__(self, name: str):
        return getattr(self._backend, name)

    def stop(self) -> None:
        self.stops += 1
        self._backend.stop()
        self.stopped.set()

    def move_to(self, xyz_mm: np.ndarray, speed_mm_per_s: float) -> np.ndarray:
        self.stopped.wait(5.0)
        return self._backend.move_to(xyz_mm, speed_mm_per_s)


def test_a_move_that_reaches_the_arm_after_a_stop_is_stopped_again(arms) -> None:
    arm = arms(wrap=_LateMoves, speed_mm_per_s=30.0)
    late = arm.execution.backend
    arm.execution.submit("goal", LOW_M, None)
    wait_until(lambda: arm.execution._busy_with is not None, what="the goal taken by the worker")
    arm.execution.stop_now(latch=False, source="test", reason="stop requested")
    (outcome,) = arm.recorder.wait_outcomes(1)
    assert outcome.reason == "interrupted" and late.stops == 2
    assert np.linalg.norm(arm.rig.twin.position_mm() - np.array(LOW_M) * 1000.0) > 5.0


class _SlowStops:
    """The real backend, with each stop taking 0.5 s to leave (a loaded host, a slow line): an e-stop answers
    before its stop and pump off have reached the arm."""

    def __init__(self, backend: ArmBackend) -> None:
        self._backend = backend

    def __getattr__(self, name: str):
        return getattr(self._backend, name)

    def stop(self) -> None:
        time.sleep(0.5)
        self._backend.stop()


def test_a_pump_on_after_a_release_lands_after_the_estops_pump_off(arms) -> None:
    """Released and switched on while the e-stop's pump off is still on its way: the pump must end on, as its
    reply says (the CI failure this reproduces: "pump on, status 0")."""
    arm = arms(wrap=_SlowStops)
    ok, message = arm.execution.stop_now(latch=True, source="test", reason="emergency stop requested")
    assert ok and "confirmation pending" in message
    assert arm.execution.release("test")[0]
    ok, message = arm.execution.pump(True)
    assert ok and message == "pump on, status 1", message
    assert arm.execution._stopper.wait_done(5.0)  # the e-stop's stop and pump off are on the arm now
    assert arm.rig.twin.pump_status() == 1 and arm.recorder.pump_states[-1] == 1


def test_a_full_queue_refuses_at_once(arms) -> None:
    arm = arms(speed_mm_per_s=30.0)
    arm.execution.submit("goal", LOW_M, None)
    wait_until(lambda: arm.execution._busy_with is not None, what="the goal running")
    accepted = [arm.execution.submit("goal", (0.21, 0.0, 0.10), None) for _ in range(QUEUE_SIZE + 2)]
    assert accepted == [True] * QUEUE_SIZE + [False, False]
    assert [o.reason for o in arm.recorder.outcomes] == ["refused", "refused"]
    assert "command queue full" in arm.recorder.outcomes[0].message
    arm.execution.stop_now(latch=False, source="test", reason="done with it")
