"""The arm's execution: one queue of commands, run one at a time against an `ArmBackend`, and the stop path.

Every command passes `uarm.supervisor.ArmSupervisor` (validation, clipping into the move box, workspace, keep-out
and joint-path checks, the watchdog decision, the pump-on limit, the stop latch) before the backend sees it.
Threads:

- the caller's (a ROS executor, a test): `submit` and `pump`, which only queue work (`pump` waits for its answer);
- one worker thread: every blocking backend call (moves, pump, pose polls while idle);
- the stopper thread: makes the backend's stop (and the e-stop's pump off) calls, so `stop_now` answers at once
  even when the arm's reply to the stop is lost;
- the watchdog thread: one stop per relative move that runs without fresh commands; the pump-on limit.

Generations: every stop (and e-stop, and shutdown) starts a new one; a command queued under an older one is
dropped, never run. A command the worker took just before a stop may reach the backend after it (the race):
the stopper then stops once more. A command that waited too long is dropped as stale (relative moves after
`stale_move_s`, absolute goals after `stale_goal_s`).

What it reports goes to a `Reporter` (the ROS node publishes it): each move or goal's outcome, the poses, the
pump status, a change of the latch, each command the worker ran.
"""

from __future__ import annotations

import queue
import threading
import time
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from uarm.backend import ArmBackend, ArmError, ArmRefused, MoveInterrupted
from uarm.priority import raise_priority
from uarm.supervisor import ArmSupervisor, LatchedRefusal

_MM = 1000.0
QUEUE_SIZE = 4
STOP_ANSWER_WAIT_S = 0.01  # a stop waits this long for the arm's confirmation, then answers anyway
STOP_BEFORE_NEXT_S = 5.0  # the next command waits this long for a stop still being sent, then is refused
WATCHDOG_PERIOD_S = 0.05
RACE_WINDOW_S = 0.5  # a command dispatched this shortly before a stop may reach the arm after it


@dataclass
class ArmCommand:
    kind: str  # move | goal | pump
    value: object  # the move's vector, the goal's point (anything with x, y, z, in metres), or the pump's bool
    stamp: object | None
    received: float
    generation: int  # stops (and e-stops) since start when it was queued; an older command is dropped
    done: threading.Event = field(default_factory=threading.Event)
    result: tuple[bool, str] | None = None
    dispatched_at: float = 0.0  # monotonic time the worker took it
    _state: str = "queued"  # queued -> running | cancelled
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def claim(self) -> bool:
        """The worker takes the command; False if it was cancelled (its caller gave up): never run it then."""
        with self._lock:
            if self._state != "queued":
                return False
            self._state = "running"
            return True

    def cancel(self) -> bool:
        """The caller gives up; True if the command had not started (so it never will)."""
        with self._lock:
            if self._state == "queued":
                self._state = "cancelled"
                return True
            return self._state == "cancelled"

    def finish(self, ok: bool, message: str) -> None:
        self.result = (ok, message)
        self.done.set()


@dataclass(frozen=True)
class Outcome:
    """How a move or goal ended. `reason` is machine-readable (ros_nodes.contract.COMMAND_REASONS); `severity`
    is ok, warn (interrupted) or error."""

    command: ArmCommand
    ok: bool
    message: str
    reason: str
    severity: str
    reached_mm: np.ndarray | None = None
    reached_stamp: object | None = None


class Reporter(Protocol):
    """What the execution tells the outside (the node publishes it; a test records it). Called from its threads."""

    def pose(self, position_mm: np.ndarray) -> object:
        """A measured pose; returns the stamp it was published with."""

    def pump_status(self, status: int) -> None: ...

    def outcome(self, outcome: Outcome) -> None: ...

    def latch_changed(self) -> None: ...

    def executed(self, command: ArmCommand) -> None:
        """The worker finished running `command` (after its outcome, whatever it was)."""

    def warning(self, message: str) -> None: ...

    def error(self, message: str) -> None: ...


@dataclass
class LiveSettings:
    """The settings that may change while the arm runs (read at each use)."""

    speed_mm_per_s: float
    pump_timeout_s: float
    pose_rate_hz: float


class _Stopper:
    """The one thread that calls ``backend.stop()`` (and, for an e-stop, pump off). Requests coalesce: a stop
    asked while one is running is served by one more stop after it, never by a queue of them."""

    def __init__(self, execution: ArmExecution, name: str) -> None:
        self.execution = execution
        self._cond = threading.Condition()
        self._requested = 0
        self._completed = 0
        self._pump_off = False
        self._stop = False
        self._closing = False
        self._thread = threading.Thread(target=self._run, name=f"{name}-stopper", daemon=True)
        self._thread.start()

    def request(self, stop: bool = True, pump_off: bool = False, wait_s: float = 0.0) -> bool:
        """Ask for a stop and/or pump off; wait up to ``wait_s`` for it; True if it completed in that time."""
        with self._cond:
            self._requested += 1
            ticket = self._requested
            self._stop |= stop
            self._pump_off |= pump_off
            self._cond.notify_all()
            return self._cond.wait_for(lambda: self._completed >= ticket, timeout=wait_s)

    def wait_done(self, wait_s: float) -> bool:
        """Wait up to ``wait_s`` for every stop and pump off asked so far to have been sent; True if they were."""
        with self._cond:
            ticket = self._requested
            return self._cond.wait_for(lambda: self._completed >= ticket or self._closing, timeout=wait_s)

    def _run(self) -> None:
        raise_priority(-10)
        while True:
            with self._cond:
                self._cond.wait_for(lambda: self._requested > self._completed or self._closing)
                if self._closing:
                    return
                ticket, stop, pump_off = self._requested, self._stop, self._pump_off
                self._stop = self._pump_off = False
            if stop:
                self.execution._stop_backend()
            if pump_off:
                self.execution._pump_off_now()
            with self._cond:
                self._completed = ticket
                self._cond.notify_all()

    def close(self) -> None:
        with self._cond:
            self._closing = True
            self._cond.notify_all()
        self._thread.join(timeout=2.0)


class ArmExecution:
    """The queue, the worker, the stopper and the watchdog of one arm. `start()` once the backend is connected
    (stops are served from construction on); `shutdown()` ends the threads and closes the backend."""

    def __init__(self, backend: ArmBackend, supervisor: ArmSupervisor, reporter: Reporter, *, stale_goal_s: float,
                 settings: LiveSettings, name: str = "arm") -> None:
        self.backend = backend
        self.supervisor = supervisor
        self.reporter = reporter
        self.stale_goal_s = float(stale_goal_s)
        self.settings = settings
        self.name = name
        self.faults: dict[str, int] = {"failed": 0, "interrupted": 0, "stops": 0, "estops": 0}
        self.last_error = ""
        self.closing = threading.Event()
        self._commanded_m: np.ndarray | None = None
        self._position_m: np.ndarray | None = None  # last measured pose: where the next path starts
        self._queue: queue.Queue[ArmCommand] = queue.Queue(maxsize=QUEUE_SIZE)
        self._dispatch = threading.Lock()  # orders "the worker starts a command" against "a stop was asked"
        self._generation = 0
        self._stop_asked_at = 0.0
        self._busy_with: ArmCommand | None = None
        self._stopper = _Stopper(self, name)
        self._worker: threading.Thread | None = None
        self._watchdog: threading.Thread | None = None

    def start(self) -> None:
        self._worker = threading.Thread(target=self._work, name=f"{self.name}-arm", daemon=True)
        self._worker.start()
        self._watchdog = threading.Thread(target=self._watch, name=f"{self.name}-watchdog", daemon=True)
        self._watchdog.start()

    def shutdown(self) -> None:
        """Stop the threads, then the arm: its last acts are stop and pump off (the backend's close)."""
        self.closing.set()
        self._new_generation()
        self._drain("the driver is shutting down")
        try:
            self.backend.close()  # halt + pump off on the serial arm, pump off + stop on the twin
        finally:
            if self._worker is not None:
                self._worker.join(timeout=5.0)
            self._stopper.close()
            if self._watchdog is not None:
                self._watchdog.join(timeout=1.0)

    def close_threads(self) -> None:
        """End the stopper of an execution that never started (its backend failed to connect)."""
        self._stopper.close()

    # --- the caller's side: queue -------------------------------------------------------------------
    def submit(self, kind: str, value: object, stamp: object | None) -> bool:
        """Queue a move or goal; its outcome is reported when it ends. False if it was refused at once."""
        return self._enqueue(ArmCommand(kind, value, stamp, time.monotonic(), self._generation))

    def pump(self, on: bool) -> tuple[bool, str]:
        """Switch the pump, waiting up to `pump_timeout_s` behind other commands; a call not started by then is
        cancelled and never executed later."""
        try:
            self.supervisor.check_pump(on)
        except ArmRefused as exc:
            return False, f"refused: {exc}"
        cmd = ArmCommand("pump", on, None, time.monotonic(), self._generation)
        timeout_s = self.settings.pump_timeout_s
        if self._enqueue(cmd) and not cmd.done.wait(timeout_s):
            if cmd.cancel():
                return False, (f"pump command timed out after {timeout_s} s behind other arm commands and was "
                               "cancelled: it will not be executed")
            cmd.done.wait(timeout_s)  # already running: its own serial timeout ends it
        return cmd.result or (False, "pump command did not finish")

    def _enqueue(self, cmd: ArmCommand) -> bool:
        if cmd.kind != "pump":
            self.supervisor.note_command(cmd.kind)
        try:
            self._queue.put_nowait(cmd)
            return True
        except queue.Full:
            cmd.claim()
            self._finish(cmd, False, f"refused: command queue full: at most {QUEUE_SIZE} commands in flight",
                         reason="refused")
            return False

    # --- the stop path ------------------------------------------------------------------------------
    def stop_now(self, latch: bool, source: str, reason: str) -> tuple[bool, str]:
        """Stop the arm and drop every queued command; with ``latch``, also engage the latch and switch the
        pump off. Answers within ``STOP_ANSWER_WAIT_S`` plus the time to queue the stop, whatever the arm does."""
        if latch:
            newly = self.supervisor.engage(source, reason)
            self.faults["estops"] += 1
            if newly:
                self.reporter.warning(f"EMERGENCY STOP engaged by {source}: {reason}")
        else:
            self.faults["stops"] += 1
        with self._dispatch:
            self._generation += 1
            self._stop_asked_at = time.monotonic()
        dropped = self._drain(self.supervisor.latch.describe() if latch else f"stopped by {source}")
        confirmed = self._stopper.request(stop=True, pump_off=latch, wait_s=STOP_ANSWER_WAIT_S)
        if latch:
            self.reporter.latch_changed()
        what = "arm stopped" + (", pump off" if latch else "")
        if not confirmed:
            what = "stop sent to the arm" + (" (pump off next)" if latch else "") + \
                   ", confirmation pending (see /uarm/status)"
        tail = f"{dropped} queued command(s) dropped"
        if latch:
            tail += f"; {self.supervisor.latch.describe()}"
        return True, f"{what}; {tail}"

    def release(self, source: str) -> tuple[bool, str]:
        released = self.supervisor.release(source)
        self.reporter.latch_changed()
        if released:
            self.reporter.warning(f"stop latch released by {source}")
            return True, f"stop latch released by {source}: motion and pump are allowed again"
        return True, "the stop latch was not engaged"

    def _new_generation(self) -> None:
        with self._dispatch:
            self._generation += 1

    def _drain(self, reason: str) -> int:
        dropped = 0
        while True:
            try:
                cmd = self._queue.get_nowait()
            except queue.Empty:
                return dropped
            if cmd.claim():
                dropped += 1
                self._finish(cmd, False, f"dropped: {reason}", reason="stopped")

    def _stop_backend(self) -> None:
        """Stopper thread: stop the arm; a stop the arm did not confirm engages the latch (a fault)."""
        before = self.backend.health().get("stop_failures")
        gen = self._generation
        try:
            self.backend.stop()
        except Exception as exc:  # noqa: BLE001 - a stop must never kill the stopper
            self.last_error = f"stop failed: {exc}"
        after = self.backend.health().get("stop_failures")
        if before is not None and after != before:
            self._engage_fault(f"a stop was not confirmed by the arm ({self.backend.health().get('last_error')})")
        # A command the worker took just before the stop was asked may have reached the backend only after this
        # stop: give it a moment to end as interrupted, and stop once more if it is still running.
        asked = self._stop_asked_at
        deadline = time.monotonic() + 0.3

        def raced() -> bool:
            busy = self._busy_with
            return busy is not None and busy.kind != "pump" and busy.generation < gen and \
                busy.dispatched_at > asked - RACE_WINDOW_S

        while raced() and time.monotonic() < deadline:
            time.sleep(0.01)
        if raced():
            self.backend.stop()

    def _pump_off_now(self) -> None:
        try:
            self.backend.set_pump(False)
            self.supervisor.note_pump(False)
        except (ArmError, OSError) as exc:
            self.last_error = f"pump off failed: {exc}"
            self.reporter.error(self.last_error)

    def _engage_fault(self, reason: str) -> None:
        if self.supervisor.engage("watchdog", reason):
            self.reporter.error(f"EMERGENCY STOP engaged by the watchdog: {reason}")
            self._new_generation()
            self._drain(self.supervisor.latch.describe())
            self._stopper.request(stop=False, pump_off=True)
            self.reporter.latch_changed()

    def _watch(self) -> None:
        while not self.closing.wait(WATCHDOG_PERIOD_S):
            busy = self._busy_with
            if self.supervisor.watchdog_should_stop(busy, busy.kind if busy else None):
                self.reporter.warning(f"watchdog: no command for {self.supervisor.limits.watchdog_timeout_s:.2f} s "
                                      "during a relative move; arm stopped")
                self._stopper.request(stop=True)
            silent_s = self.supervisor.watchdog_silence(self._busy_with)
            if silent_s is not None:
                self.reporter.warning(f"watchdog: no command for {silent_s:.2f} s after the last relative move (the "
                                      "learner or its link is silent): the arm holds still")
            if self.supervisor.pump_overdue():
                self.reporter.warning(f"pump on longer than pump_max_on_s={self.supervisor.limits.pump_max_on_s} "
                                      "s: switching it off")
                self._stopper.request(stop=False, pump_off=True)

    # --- worker thread: every backend call ----------------------------------------------------------
    def _work(self) -> None:
        while not self.closing.is_set():
            try:
                cmd = self._queue.get(timeout=1.0 / self.settings.pose_rate_hz)  # read each time: set live
            except queue.Empty:
                self._publish_pose_safely()
                continue
            # A command sent after a stop runs after that stop reached the arm: an e-stop's pump off still on the
            # wire must not land after a "pump on" that followed the release (the pump would be off, the reply
            # "pump on"). Unclaimed while it waits, so its caller may still cancel it.
            if not self._stopper.wait_done(STOP_BEFORE_NEXT_S):
                if cmd.claim():
                    self._finish(cmd, False, f"not run: the last stop was still being sent to the arm after "
                                 f"{STOP_BEFORE_NEXT_S:.0f} s (see /uarm/status)", reason=self._failure_reason())
                continue
            with self._dispatch:
                if not cmd.claim():
                    continue  # cancelled by its caller (timed out) or dropped by a stop
                if cmd.generation != self._generation:
                    self._finish(cmd, False, "dropped: a stop came after it was sent", reason="stopped")
                    continue
                cmd.dispatched_at = time.monotonic()
                self._busy_with = cmd
            try:
                self._execute(cmd)
                self.reporter.executed(cmd)
            finally:
                self._busy_with = None

    def stale_after_s(self, kind: str) -> float:
        """How long a command of `kind` may wait in the queue before it is dropped unrun."""
        return self.supervisor.limits.stale_move_s if kind == "move" else self.stale_goal_s

    def _is_stale(self, cmd: ArmCommand) -> bool:
        # Relative moves through the supervisor, which counts them (dropped_stale); absolute goals here.
        if cmd.kind == "move":
            return self.supervisor.is_stale(cmd.kind, cmd.received)
        return time.monotonic() - cmd.received > self.stale_goal_s

    def _execute(self, cmd: ArmCommand) -> None:
        try:
            if cmd.kind == "pump":
                self._execute_pump(cmd)
                return
            if self._is_stale(cmd):
                self._finish(cmd, False, f"dropped: stale {cmd.kind}: it waited more than "
                             f"{self.stale_after_s(cmd.kind)} s", reason="stale")
                return
            position = self._position_m
            if position is None:
                position = np.asarray(self.backend.position_mm(), float) / _MM
            target_m = self.supervisor.plan(cmd.kind, cmd.value, position, self._commanded_m)
            reached = self.backend.move_to(target_m * _MM, self.settings.speed_mm_per_s)
            self._commanded_m = target_m
            self._position_m = np.asarray(reached, float) / _MM
            stamp = self.reporter.pose(reached)
            self._finish(cmd, True, "done", reached_mm=reached, reached_stamp=stamp)
        except MoveInterrupted as exc:  # stopped short (watchdog, STOP, ESTOP): never reported as done
            self.faults["interrupted"] += 1
            self._commanded_m = None
            reached = exc.position_mm
            if reached is None:
                try:
                    reached = self.backend.position_mm()
                except (ArmError, OSError):
                    reached = None
            stamp = self.reporter.pose(reached) if reached is not None else None
            if reached is not None:
                self._position_m = np.asarray(reached, float) / _MM
            self._finish(cmd, False, f"interrupted: {exc}", reached_mm=reached, reached_stamp=stamp,
                         severity="warn", reason="interrupted")
        except ArmRefused as exc:  # the supervisor's refusals, the latch's included (with its state and reason)
            self._finish(cmd, False, f"refused: {exc}", reason="refused")
        except (ArmError, OSError) as exc:
            self.faults["failed"] += 1
            self.last_error = str(exc)
            self._position_m = None
            self._commanded_m = None
            self.reporter.error(f"{cmd.kind} failed: {exc}")
            self._finish(cmd, False, f"failed: {exc}", reason=self._failure_reason())

    def _execute_pump(self, cmd: ArmCommand) -> None:
        self.supervisor.check_pump(cmd.value)  # the latch may have engaged while it waited
        self.backend.set_pump(cmd.value)
        if cmd.value and self.supervisor.engaged:  # latched between the check and the wire: undo it
            self.backend.set_pump(False)
            raise LatchedRefusal(f"pump on undone: {self.supervisor.latch.describe()}")
        self.supervisor.note_pump(cmd.value)
        status = self.backend.pump_status()
        self.reporter.pump_status(int(status))
        self._finish(cmd, True, f"pump {'on' if cmd.value else 'off'}, status {status}")

    def _publish_pose_safely(self) -> None:
        try:
            position = self.backend.position_mm()
            self._position_m = np.asarray(position, float) / _MM
            self.reporter.pose(position)
            self.reporter.pump_status(int(self.backend.pump_status()))
        except (ArmError, OSError) as exc:
            self.last_error = str(exc)

    def _failure_reason(self) -> str:
        """Why the backend failed, for the outcome's ``reason``: ``power`` when the arm reports no external power,
        else ``link`` (the port, the wire or the firmware did not answer as it should)."""
        try:
            power = self.backend.health().get("external_power", "unknown")
        except (ArmError, OSError):
            power = "unknown"
        return "power" if power == "off" else "link"

    def _finish(self, cmd: ArmCommand, ok: bool, message: str, reached_mm=None, reached_stamp=None,
                severity: str | None = None, reason: str = "done") -> None:
        """Answer a command: the pump's caller, or one outcome per move or goal."""
        if cmd.kind != "pump":
            self.reporter.outcome(Outcome(cmd, ok, message, reason, severity or ("ok" if ok else "error"),
                                          reached_mm, reached_stamp))
        cmd.finish(ok, message)
