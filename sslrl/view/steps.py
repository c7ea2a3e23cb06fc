"""The learner's steps as seen on the wire, for the view's plots: no learner code, only its topics.

A step is a move on ``/uarm/move``; its result on ``/uarm/command_result`` says where the arm got to (or that the
driver refused it, as in a dry run); its reward is the first one on ``/target/reward`` stamped at or after that
pose (the learner's own rule). Absolute goals (``/uarm/goal``) are the reset routine's: the first one after some
steps closes the episode, and its return (the sum of its step rewards) is reported."""

from __future__ import annotations

from dataclasses import dataclass

from uarm.motion_limits import MAX_STEP_M


@dataclass
class StepEvent:
    stamp_ns: int
    reward: float
    distance_m: float
    success: bool


@dataclass
class StepTracker:
    max_step_m: float = MAX_STEP_M.default
    steps: int = 0
    episodes: int = 0
    refused: int = 0
    episode_steps: int = 0
    episode_return: float = 0.0
    last_episode_return: float | None = None
    last_action: tuple[float, float, float] | None = None
    last_move_ns: int | None = None
    step_period_s: float | None = None
    _waiting_since_ns: int | None = None

    def __post_init__(self) -> None:
        problem = MAX_STEP_M.problem("max_step_m", self.max_step_m)  # the learner could not have sent more
        if problem is not None:
            raise ValueError(problem)

    def on_move(self, stamp_ns: int, vector_m: tuple[float, float, float]) -> float | None:
        """A move left the learner; returns the step period (seconds since the previous move) when known."""
        self.last_action = tuple(float(v) / self.max_step_m for v in vector_m)
        period = None
        if self.last_move_ns is not None and stamp_ns > self.last_move_ns:
            period = (stamp_ns - self.last_move_ns) / 1e9
            self.step_period_s = period
        self.last_move_ns = stamp_ns
        return period

    def on_result(self, kind: str, ok: bool, command_ns: int, reached_ns: int | None) -> float | None:
        """A command finished. For a move, the step now waits for its reward; a goal after steps ends the episode
        (returns its return)."""
        if kind == "uarm/move":
            if not ok:
                self.refused += 1
            self._waiting_since_ns = reached_ns if ok and reached_ns is not None else command_ns
            return None
        if kind == "uarm/goal" and self.episode_steps > 0:
            return self.end_episode()
        return None

    def on_reward(self, stamp_ns: int, reward: float, distance_m: float, success: bool) -> StepEvent | None:
        """A reward arrived; returns the step it completes, if one was waiting for it."""
        if self._waiting_since_ns is None or stamp_ns < self._waiting_since_ns:
            return None
        self._waiting_since_ns = None
        self.steps += 1
        self.episode_steps += 1
        self.episode_return += reward
        return StepEvent(stamp_ns, reward, distance_m, success)

    def end_episode(self) -> float:
        value = self.episode_return
        self.last_episode_return = value
        self.episodes += 1
        self.episode_steps = 0
        self.episode_return = 0.0
        self.last_move_ns = None  # the period across a reset is not a control period
        return value
