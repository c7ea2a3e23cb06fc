"""Move confirmation per firmware dialect: when a uArm move has ended, and where the arm is then.

- 3.x answers `ok` when the move is queued; then `M2200` is polled (a lost poll is asked again) until the arm says
  twice that it stopped, and the pose is measured. Its reply starts the move's deadline.
- 4.x answers when the arm is idle again; when that reply is overdue the encoders (`P2220`) are read: at the target
  is arrived (the reply was lost after the move ran), still at the start is a move the board never got (sent again;
  its deadline runs from that send), anywhere else still is stopped (stop(), or blocked by contact).

A move fails only when the arm is measured not to have arrived by its deadline: its own time (distance / speed)
plus `move_margin_s`, at most `move_timeout_s`. A move that stop() interrupted is always `MoveInterrupted`, never a
failure that a retry could repeat. The host also refuses what the firmware would: unreachable targets, 3.x paths
through the base, speeds above the firmware's fastest (clamped and said).
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod

import numpy as np

from uarm import wire
from uarm.backend import ArmError, ArmRefused, MoveInterrupted
from uarm.kinematics import min_radius_mm, segment_clears_base
from uarm.serial_channel import Pending, no_payload
from uarm.serial_session import BoardSession

_V3_IDLE_POLL_S = 0.05  # M2200 polling period on 3.x (an `@9 V0` event wakes the poll early)
_V4_POLL_S = 0.1  # P2220 polling period on 4.x while a move's reply is overdue
_MOVE_RESENDS = 2  # 4.x: times a move that never started is sent again
# The fastest tool speed each firmware is given: 3.x F10000 mm/min, the highest feed of the SDK's defaults and the
# official ROS node; 4.x F200, the top of the protocol PDF's "F = 0~200" (reference 1.0). Faster is clamped.
MAX_SPEED_MM_PER_S = {"3.x": 10000.0 / 60.0, "4.x": 200.0}


def mm(xyz: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.1f}" for v in xyz) + ") mm"


class MoveConfirmation(ABC):
    """What both dialects share: the checks before sending, the deadline, stopping and the final measurement."""

    dialect = ""
    refusal_codes: tuple[int, ...] = (22,)
    halt_commands: tuple[str, ...] = ()

    def __init__(
        self, session: BoardSession, *, move_timeout_s: float, move_margin_s: float, arrival_tolerance_mm: float
    ) -> None:
        self.session = session
        self.channel = session.channel
        self.port = session.port
        self.move_timeout_s = move_timeout_s
        self.move_margin_s = move_margin_s
        self.arrival_tolerance_mm = arrival_tolerance_mm
        self.speed_mm_per_s = 100.0  # the speed of the move in progress (or the last one)

    # ------------------------------------------------------------------ before sending
    def check_path(self, target: np.ndarray) -> None:  # noqa: B027 - a hook: 4.x has no path rule
        """Raise ArmRefused for a path to a reachable `target` that the firmware would refuse (none here)."""

    def clamped_speed(self, speed: float) -> float:
        """`speed` within the firmware's fastest; a faster one is clamped, counted and said in `last_error`."""
        fastest = MAX_SPEED_MM_PER_S[self.dialect]
        if speed <= fastest:
            return speed
        with self.session.lock:
            self.session.counters.speeds_clamped += 1
            self.channel.last_error = (
                f"speed {speed:g} mm/s is above firmware {self.dialect}'s fastest ({fastest:.1f} mm/s): moved at "
                f"{fastest:.1f} mm/s"
            )
        return fastest

    # ------------------------------------------------------------------ the move
    def execute(self, target: np.ndarray, command: str, generation: int) -> np.ndarray:
        """Send the move and confirm where it ended; `generation` is the stop generation it was asked under."""
        session = self.session
        started = time.monotonic()
        with session.lock:
            session.counters.moves += 1
            start = None if session.last_pose is None else session.last_pose.copy()
        if start is None:  # the move's own time, and whether it ever started, are measured from here
            start = session.confirmed_pose(after=started)
        own_time = float(np.linalg.norm(target - start)) / self.speed_mm_per_s
        deadline = self.own_deadline(own_time, started)
        try:
            pose = self.confirm(target, command, generation, start, own_time, started, deadline)
        except MoveInterrupted:
            raise
        except ArmError as exc:
            if self.channel.stop_generation == generation:
                raise
            # stop() came first: the move is interrupted whatever went wrong while confirming where it stopped
            # (a lost reply, a dead link); it must never read as a failure that a retry could repeat.
            raise MoveInterrupted(f"{self.port}: move to {mm(target)} interrupted by stop(); where the arm "
                                  f"stopped is not confirmed: {exc}", None) from exc
        if self.channel.stop_generation != generation:
            raise MoveInterrupted(
                f"{self.port}: move to {mm(target)} interrupted by stop(); the arm stopped at {mm(pose)}", pose
            )
        return pose

    @abstractmethod
    def confirm(
        self,
        target: np.ndarray,
        command: str,
        generation: int,
        start: np.ndarray,
        own_time: float,
        started: float,
        deadline: float,
    ) -> np.ndarray:
        """Send `command` and return the confirmed pose once the move ended (per dialect)."""

    def wake(self) -> None:
        """stop() was called: a waiting move looks at the arm now, not at its deadline (lock held)."""
        self.session.events.notify_all()

    def own_deadline(self, own_time: float, sent_at: float) -> float:
        """A move sent (and accepted) at `sent_at` must have ended by then."""
        return sent_at + min(self.move_timeout_s, own_time + self.move_margin_s)

    def halt(self) -> None:
        """Stop motion and drop queued moves. `!` is avoided (reference 1.1)."""
        with self.session.lock:
            if self.session.booting:
                return  # a board that is resetting is not moving, and would ignore the command
        problem: ArmError | None = None
        for command in self.halt_commands:
            try:
                self.session.command(command)
            except ArmError as exc:  # still send the rest: a suspended 4.x queue would block every later move
                problem = problem or exc
        with self.session.lock:
            self.session.v3_commanded = None  # M2000 re-targets to wherever the arm stopped
            self.session.motion_unsettled = problem is not None
        if problem is not None:
            raise problem

    def _refused(self, reply: wire.Reply, target: np.ndarray, command: str) -> None:
        if reply.error_code in self.refusal_codes:
            with self.session.lock:
                self.session.counters.firmware_refusals += 1
                self.session.counters.refusals += 1
            raise ArmRefused(
                f"{self.port}: firmware {self.session.firmware} refused the move to {mm(target)}: "
                f"{reply.describe_error()}; its reachability check disagrees with the host's at the workspace "
                "boundary, choose a target further inside"
            )
        self.session.raise_for_error(reply, command)

    def _arrived_or_fail(self, target: np.ndarray, deadline: float) -> np.ndarray:
        """The deadline passed without the firmware saying the move ended: measure where the arm is."""
        pose = self.session.confirmed_pose(after=time.monotonic(), expect=target)
        if wire.poses_agree(pose, target, self.arrival_tolerance_mm):
            return pose
        raise ArmError(
            f"{self.port}: the arm did not arrive at {mm(target)} within the move's deadline "
            f"(its own time + move_margin_s={self.move_margin_s} s, at most move_timeout_s={self.move_timeout_s} s);"
            f" it was measured at {mm(pose)} and is being stopped. Lower the distance or raise the speed"
        )

    def _raise_if_link_lost(self) -> None:
        """After a failed poll: a dead link or a board reset ends the move; a lost reply does not."""
        link = self.channel.link
        with self.session.lock:
            reset = self.session.booting or self.session.needs_init
        if link is None or not link.alive:
            raise ArmError(f"{self.port}: serial link lost ({link.reason if link else 'not open'}) during a move")
        if reset:
            raise ArmError(f"{self.port}: the board reset during a move ({self.channel.last_error})")


class V3MoveConfirmation(MoveConfirmation):
    """3.x: `ok` means queued; then poll `M2200` until two answers in a row say stopped, and measure."""

    dialect = "3.x"
    refusal_codes = (22, 26)  # E26 = path through the base ("routine unavailable")
    halt_commands = ("M2000",)

    def check_path(self, target: np.ndarray) -> None:
        """3.x refuses (E26) a straight path that passes too close to the base axis."""
        session = self.session
        start = session.v3_commanded
        if start is None:
            decimals = wire.DECIMALS[self.dialect]
            start = np.array(session.query_agreed("P2220", lambda tokens: tuple(wire.parse_xyz(tokens, decimals))))
            with session.lock:
                session.v3_commanded = start
        clearance = min_radius_mm(float(target[2]), self.dialect)
        if not segment_clears_base(start, target, clearance):
            with session.lock:
                session.counters.refusals += 1
            raise ArmRefused(
                f"{self.port}: not sent: the path from {mm(start)} to {mm(target)} passes within "
                f"{clearance:.1f} mm of the base axis, which firmware 3.x refuses (E26); go via a waypoint"
            )

    def confirm(
        self,
        target: np.ndarray,
        command: str,
        generation: int,
        start: np.ndarray,
        own_time: float,
        started: float,
        deadline: float,
    ) -> np.ndarray:
        session = self.session
        # Absolute: asking again cannot double it.
        reply = self.channel.request(command, gate_generation=generation, validate=no_payload)
        self._refused(reply, target, command)
        with session.lock:
            session.v3_commanded = target.copy()
        # The reply says the move was queued: it runs from now at the latest, not from a first send that was lost.
        deadline = max(deadline, self.own_deadline(own_time, time.monotonic()))
        stopped_answers = 0
        while time.monotonic() < deadline:
            interrupted = self.channel.stop_generation != generation
            asked_at = time.monotonic()
            with session.lock:
                stopped_before = session.stopped_at
            try:
                moving = session.query(
                    "M2200", lambda tokens: wire.parse_value(tokens, (0, 1)), timeout_s=max(0.05, deadline - asked_at)
                )
            except ArmError:
                self._raise_if_link_lost()
                continue  # every re-ask of this poll was lost: poll again until the deadline
            stopped_answers = stopped_answers + 1 if not moving else 0
            if stopped_answers >= 2 or (interrupted and stopped_answers >= 1):
                # A changed digit can turn V1 into V0 once; the pose then settles the question.
                return session.confirmed_pose(after=asked_at, expect=None if interrupted else target)
            with session.events:
                if session.stopped_at == stopped_before:
                    session.events.wait(timeout=_V3_IDLE_POLL_S)
        return self._arrived_or_fail(target, deadline)


class V4MoveConfirmation(MoveConfirmation):
    """4.x: `ok` comes when the arm is idle again; an overdue reply is settled by reading the encoders."""

    dialect = "4.x"
    refusal_codes = (22,)
    halt_commands = ("S1000 V0", "S1100")  # suspend, then motion reset (clears the queue, accepts moves again)

    def __init__(self, session: BoardSession, **limits: float) -> None:
        super().__init__(session, **limits)
        self._waiting: Pending | None = None  # the move waiting for its reply (stop() wakes it)

    def wake(self) -> None:
        if self._waiting is not None:
            self._waiting.arrived.set()
        super().wake()

    def confirm(
        self,
        target: np.ndarray,
        command: str,
        generation: int,
        start: np.ndarray,
        own_time: float,
        started: float,
        deadline: float,
    ) -> np.ndarray:
        session, channel = self.session, self.channel
        pending = Pending(command)
        with session.lock:
            self._waiting = pending
        try:
            channel.transmit(pending, generation)
            deadline = max(deadline, self.own_deadline(own_time, time.monotonic()))
            check_at = started + own_time + channel.retry_interval_s
            previous: np.ndarray | None = None
            resends = 0
            while True:
                now = time.monotonic()
                if now >= deadline:
                    break
                if pending.arrived.wait(max(0.0, min(check_at, deadline) - now)):
                    reply = channel.take(pending, no_payload)
                    if reply is not None:
                        self._refused(reply, target, command)
                        interrupted = channel.stop_generation != generation
                        return session.confirmed_pose(after=time.monotonic(), expect=None if interrupted else target)
                    check_at = time.monotonic()  # a corrupted reply, or stop(): the pose tells, now
                    continue
                if time.monotonic() < check_at:
                    continue
                interrupted = channel.stop_generation != generation
                poll_s = max(_V4_POLL_S, 4.0 * session.pose_tolerance_mm / self.speed_mm_per_s)
                check_at = time.monotonic() + poll_s
                try:
                    reading = session.read_pose_once(after=time.monotonic())
                except ArmError:
                    self._raise_if_link_lost()
                    continue
                if not interrupted and wire.poses_agree(reading, target, self.arrival_tolerance_mm):
                    with session.lock:
                        session.counters.moves_confirmed_by_polling += 1
                    return session.confirmed_pose(after=time.monotonic(), expect=target, first=reading)
                still = previous is not None and wire.poses_agree(reading, previous, session.pose_tolerance_mm)
                previous = reading
                if not still:
                    continue  # moving (or a corrupted reading): look again
                never_started = wire.poses_agree(reading, start, session.pose_tolerance_mm) and not wire.poses_agree(
                    start, target, 2.0 * session.pose_tolerance_mm
                )
                if never_started and not interrupted and resends < _MOVE_RESENDS:
                    resends += 1
                    with session.lock:
                        session.counters.lost_moves_resent += 1
                    channel.transmit(pending, generation)  # lost before the board: it never ran
                    sent_at = time.monotonic()
                    # The move runs from this send: its deadline does too (the lost send's time is not its own).
                    deadline = self.own_deadline(own_time, sent_at)
                    check_at = sent_at + own_time + channel.retry_interval_s
                    previous = None
                    continue
                if interrupted or not never_started:
                    # Still, neither at the start nor at the target: stopped (stop(), or blocked by contact)
                    # and its reply lost.
                    return session.confirmed_pose(after=time.monotonic(), first=reading)
        finally:
            with session.lock:
                self._waiting = None
            channel.finish(pending)
        return self._arrived_or_fail(target, deadline)
