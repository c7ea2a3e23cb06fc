"""``ArmSupervisor``: the one object every arm command passes before it reaches the wire (no ROS, no MuJoCo).

It owns the limits and the latch (STYLE.md 13: ros2_control's limit enforcement between controller and
hardware; SenseAct's safety box; an IEC 60204-1 style latched stop):

- command validation: three real, finite numbers, nothing else;
- relative moves: at most ``max_step_m`` per axis, clipped into the move box;
- absolute goals: inside the workspace;
- every target: the arm's own reachability, and the whole joint-interpolated G0 path (sampled in joint space,
  not only its end) above the table floor, outside every keep-out volume and inside the workspace;
- the stale-move drop (a relative move that waited too long in the queue is not executed);
- the watchdog decision: one stop per move that runs without fresh commands, never a flood; and one notice per
  silence, when the learner's cycle of relative moves stops for ``SILENCE_BOUNDS`` watchdog bounds (a cut link, a
  stalled learner) while no move runs: the arm holds still, and the node says so;
- the pump-on time limit;
- the LATCH: once engaged (service, launcher key, CLI, watchdog fault) it refuses every motion and pump-on
  until released explicitly, and every refusal says that it is engaged, by whom and why.

Millimetres appear only at the reachability/kinematics boundary; everything else is metres in uarm_base.
Thread-safe: the node's callbacks, its worker and its safety thread call it concurrently.
"""

from __future__ import annotations

import math
import numbers
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uarm.backend import ArmRefused
from uarm.kinematics import UnreachableError, forward_kinematics, inverse_kinematics
from uarm.motion_limits import MAX_STEP_M
from uarm.safety import SafetyGeometry

_MM = 1000.0
MOTION_KINDS = ("move", "goal")
SILENCE_BOUNDS = 2.0
"""A silence is noticed after this many watchdog bounds without a command since the last relative move."""


class LatchedRefusal(ArmRefused):
    """Refused because the stop latch is engaged; the message carries its state and reason."""


@dataclass(frozen=True)
class SupervisorLimits:
    max_step_m: float = MAX_STEP_M.default  # largest relative move per axis (uarm.motion_limits)
    watchdog_timeout_s: float = 1.0  # a relative move running this long without a new command is stopped
    stale_move_s: float = 2.0  # a relative move older than this when its turn comes is dropped
    pump_max_on_s: float = 60.0  # the pump is switched off after this long on (0: no limit)

    def __post_init__(self) -> None:
        problems = []
        step_problem = MAX_STEP_M.problem("max_step_m", self.max_step_m)
        if step_problem is not None:
            problems.append(step_problem)
        if not (math.isfinite(self.watchdog_timeout_s) and self.watchdog_timeout_s > 0):
            problems.append(f"watchdog_timeout_s must be > 0, got {self.watchdog_timeout_s}")
        if not (math.isfinite(self.stale_move_s) and self.stale_move_s > 0):
            problems.append(f"stale_move_s must be > 0, got {self.stale_move_s}")
        if not (math.isfinite(self.pump_max_on_s) and self.pump_max_on_s >= 0):
            problems.append(f"pump_max_on_s must be >= 0 (0: no limit), got {self.pump_max_on_s}")
        if problems:
            raise ValueError("; ".join(problems))


@dataclass(frozen=True)
class LatchState:
    engaged: bool
    source: str = ""  # service, launcher, cli, watchdog, ...
    reason: str = ""
    since: float = 0.0  # wall-clock time.time() of the change
    count: int = 0  # how many times it was engaged

    def describe(self) -> str:
        if not self.engaged:
            return "stop latch released"
        when = time.strftime("%H:%M:%S", time.localtime(self.since))
        return (f"EMERGENCY STOP ENGAGED (by {self.source} at {when}: {self.reason}); "
                "release it with `sslrl resume` or the /uarm/release service")


class ArmSupervisor:
    def __init__(self, geometry: SafetyGeometry, limits: SupervisorLimits = SupervisorLimits(),
                 reachable: Callable[[np.ndarray], bool] | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """``reachable(xyz_mm)``: the arm's own reachability rule (the backend's), checked for every target."""
        self.geometry = geometry
        self.limits = limits
        self._reachable = reachable
        self._clock = clock
        self._lock = threading.Lock()
        self._latch = LatchState(False)
        self._last_command = clock()
        self._last_kind = ""  # of the last motion command: a silence counts after a relative move only
        self._silence_noticed = True  # nothing to notice before the first move
        self._watchdog_stopped: object | None = None  # the move the watchdog already stopped
        self._pump_on_since: float | None = None
        self.counts = {"refused": 0, "refused_latched": 0, "clipped": 0, "dropped_stale": 0, "watchdog_stops": 0,
                       "watchdog_silences": 0, "pump_timeouts": 0}

    # ================================================================== the latch
    @property
    def latch(self) -> LatchState:
        with self._lock:
            return self._latch

    @property
    def engaged(self) -> bool:
        return self.latch.engaged

    def engage(self, source: str, reason: str) -> bool:
        """Engage the latch; True if it was released before (the caller stops the arm either way)."""
        with self._lock:
            if self._latch.engaged:
                return False
            self._latch = LatchState(True, source, reason or "no reason given", time.time(), self._latch.count + 1)
            return True

    def release(self, source: str) -> bool:
        """Release the latch (a deliberate act); True if it was engaged."""
        with self._lock:
            if not self._latch.engaged:
                return False
            self._latch = LatchState(False, source, f"released by {source}", time.time(), self._latch.count)
            self._watchdog_stopped = None
            self._last_command = self._clock()
            return True

    def _refuse_if_latched(self, what: str) -> None:
        latch = self.latch
        if latch.engaged:
            with self._lock:
                self.counts["refused"] += 1
                self.counts["refused_latched"] += 1
            raise LatchedRefusal(f"{what} refused: {latch.describe()}")

    # ================================================================== validation
    def _refuse(self, message: str) -> ArmRefused:
        with self._lock:
            self.counts["refused"] += 1
        return ArmRefused(message)

    def vector(self, value, kind: str) -> np.ndarray:
        """Three real, finite numbers (a sequence or an object with x, y, z) as a float array, or ArmRefused."""
        if all(hasattr(value, axis) for axis in "xyz"):
            value = (value.x, value.y, value.z)
        try:
            items = list(value)
        except TypeError:
            raise self._refuse(f"{kind} {value!r} is not three numbers") from None
        if len(items) != 3 or not all(isinstance(v, numbers.Real) and not isinstance(v, bool) for v in items):
            raise self._refuse(f"{kind} {items!r} is not three real numbers (m)")
        v = np.array(items, dtype=float)
        if not np.all(np.isfinite(v)):
            raise self._refuse(f"non-finite {kind} {v.tolist()}: NaN and inf are never sent")
        return v

    def plan(self, kind: str, value, position_m: np.ndarray | None, commanded_m: np.ndarray | None = None
             ) -> np.ndarray:
        """The target (m) for a MOVE (relative) or GOAL (absolute), or ArmRefused / LatchedRefusal saying why.

        ``position_m``: where the arm is (the path's start); ``commanded_m``: the last commanded target, which
        relative moves are added to (the position when None)."""
        if kind not in MOTION_KINDS:
            raise self._refuse(f"unknown command kind {kind!r}; expected one of {MOTION_KINDS}")
        self._refuse_if_latched(kind)
        v = self.vector(value, kind)
        if kind == "move":
            limit = self.limits.max_step_m
            if np.any(np.abs(v) > limit * (1 + 1e-6)):
                raise self._refuse(f"relative move {np.round(v, 4).tolist()} m exceeds max_step_m {limit} m per axis")
            base = commanded_m if commanded_m is not None else position_m
            if base is None:
                raise self._refuse("relative move refused: the arm's position is unknown")
            wanted = np.asarray(base, float) + v
            target = self.geometry.move_box().clip(wanted)
            if not np.allclose(target, wanted):
                with self._lock:
                    self.counts["clipped"] += 1
        else:
            box = self.geometry.workspace_box()
            if not box.contains(v):
                raise self._refuse(f"goal {np.round(v, 4).tolist()} m is outside the workspace box {box.describe()}")
            target = v
        self.check_path(position_m, target)
        return target

    def check_path(self, start_m: np.ndarray | None, target_m: np.ndarray) -> None:
        """Refuse a target whose G0 path (joint-interpolated) or end breaks a rule. A path that starts outside
        the workspace (e.g. at power-up) may leave it only on its way in; the floor and keep-outs always hold."""
        target_m = np.asarray(target_m, float)
        target_mm = target_m * _MM
        if self._reachable is not None and not self._reachable(target_mm):
            raise self._refuse(f"target {np.round(target_mm, 1).tolist()} mm is not reachable by the arm")
        points = self.path_points(start_m, target_m)
        workspace = self.geometry.workspace_box()
        enforce_workspace = start_m is None or workspace.contains(start_m)
        for point in points:
            problem = self.geometry.violation(point)
            if problem is None and enforce_workspace and not workspace.contains(point, tol=1e-4):
                problem = f"it leaves the workspace {workspace.describe()}"
            if problem is not None:
                raise self._refuse(f"path to {np.round(target_m, 4).tolist()} m refused at "
                                   f"{np.round(point, 4).tolist()} m: {problem}")

    def path_points(self, start_m: np.ndarray | None, target_m: np.ndarray) -> np.ndarray:
        """Tool positions (m) along the firmware's joint-interpolated G0 from start to target, every
        ``path_step_deg`` of the joint that turns most (a straight line when the start has no IK solution)."""
        target_m = np.asarray(target_m, float)
        if start_m is None:
            return target_m[None, :]
        start_m = np.asarray(start_m, float)
        try:
            a0 = inverse_kinematics(start_m * _MM)
            a1 = inverse_kinematics(target_m * _MM)
        except UnreachableError:
            steps = max(1, math.ceil(np.linalg.norm(target_m - start_m) / 0.005))
            return np.linspace(start_m, target_m, steps + 1)
        steps = max(1, math.ceil(float(np.max(np.abs(a1 - a0))) / self.geometry.path_step_deg))
        angles = np.linspace(a0, a1, steps + 1)
        points = np.array([forward_kinematics(a) for a in angles]) / _MM
        points[0], points[-1] = start_m, target_m
        return points

    def check_pump(self, on: bool) -> None:
        """Pump off is always allowed; pump on is refused while latched."""
        if not isinstance(on, bool | np.bool_):
            raise self._refuse(f"pump request {on!r} is not a boolean")
        if on:
            self._refuse_if_latched("pump on")

    # ================================================================== queue, watchdog, pump timer
    def note_command(self, kind: str = "move") -> None:
        """A new motion command arrived (the watchdog's heartbeat)."""
        with self._lock:
            self._last_command = self._clock()
            self._last_kind = kind
            self._silence_noticed = False

    def is_stale(self, kind: str, received: float) -> bool:
        """Whether a relative move that arrived at ``received`` (this clock) is too old to execute now."""
        if kind != "move" or self._clock() - received <= self.limits.stale_move_s:
            return False
        with self._lock:
            self.counts["dropped_stale"] += 1
        return True

    def watchdog_should_stop(self, running: object | None, kind: str | None) -> bool:
        """True once for a relative move ``running`` (any hashable id) that has run ``watchdog_timeout_s``
        without a new command; never again for the same move (one stop per stale move, not a flood)."""
        with self._lock:
            if running is None or kind != "move" or running is self._watchdog_stopped:
                return False
            if self._clock() - self._last_command <= self.limits.watchdog_timeout_s:
                return False
            self._watchdog_stopped = running
            self._silence_noticed = True  # the stop says it: no second notice for this silence
            self.counts["watchdog_stops"] += 1
            return True

    def watchdog_silence(self, running: object | None) -> float | None:
        """The silence's length in seconds, once per silence: no command for ``SILENCE_BOUNDS`` watchdog bounds
        since the last relative move, and no command running (the arm holds still); else None."""
        with self._lock:
            silent_s = self._clock() - self._last_command
            if (running is not None or self._silence_noticed or self._last_kind != "move"
                    or silent_s <= SILENCE_BOUNDS * self.limits.watchdog_timeout_s):
                return None
            self._silence_noticed = True
            self.counts["watchdog_silences"] += 1
            return silent_s

    def note_pump(self, on: bool) -> None:
        with self._lock:
            if not on:
                self._pump_on_since = None
            elif self._pump_on_since is None:
                self._pump_on_since = self._clock()

    def pump_overdue(self) -> bool:
        """True once when the pump has been on longer than ``pump_max_on_s`` (the caller switches it off)."""
        with self._lock:
            limit = self.limits.pump_max_on_s
            if limit <= 0 or self._pump_on_since is None or self._clock() - self._pump_on_since <= limit:
                return False
            self._pump_on_since = None
            self.counts["pump_timeouts"] += 1
            return True

    def status(self) -> dict[str, str]:
        """Key/values for the driver's status: the latch and the supervisor's counts."""
        latch = self.latch
        with self._lock:
            counts = dict(self.counts)
        return {"latch": "engaged" if latch.engaged else "released", "latch_source": latch.source,
                "latch_reason": latch.reason, "latch_count": str(latch.count),
                **{k: str(v) for k, v in counts.items()}}
