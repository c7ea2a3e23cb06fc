"""The learner's /reset call, made to survive a lost request or a lost reply (a link cut between two hosts).

The reset node publishes its state and the latest reset's outcome on the latched ``/reset/outcome`` (on every
change and at 1 Hz) and answers a call that arrives while a reset runs with that reset's outcome. The caller
waits for the reply; every ``reply_s`` without one it reads the outcome topic instead:

- a reset that started after the call (or ran after it was sent) and finished at least ``min(1 s, reply_s / 2)``
  ago (its reply would have come by then): its outcome is the answer (the reply was lost);
- such a reset still running: keep waiting (for the reply or the outcome), never call again;
- a fresh outcome (published over ``reply_s / 2`` after the call) that shows no reset since the call: the request
  never arrived, so call again (a copy that still arrives late joins the reset the new call started);
- no fresh outcome: the link is still down; look again after ``reply_s``.

A reset node without the outcome topic leaves the plain call: a reply, or ``ServiceTimeout`` after
``timeout_s``. Stamps of the outcome are on the robot host's clock: ``offset_ns`` (robot - ours) converts.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from rclpy.node import Node

from ros_nodes import contract
from ros_nodes.link_meter import LinkMeter
from ros_nodes.service_call import ServiceTimeout, ServiceUnavailable


@dataclass(frozen=True)
class ResetOutcome:
    """One /reset/outcome message (stamps in ns on the robot host's clock)."""

    state: str
    reset: int
    started_ns: int
    stamp_ns: int
    success: bool
    message: str

    @classmethod
    def from_msg(cls, msg) -> ResetOutcome:
        values = {kv.key: kv.value for kv in msg.values}
        started = values.get("started_stamp", "")
        return cls(state=values.get("state", ""), reset=int(values.get("reset", "0") or 0),
                   started_ns=contract.str_to_ns(started) if started else 0,
                   stamp_ns=contract.str_to_ns(values["stamp"]) if values.get("stamp") else 0,
                   success=values.get("success") == "True", message=msg.message)


class ResetCaller:
    """``call()`` answers (success, message) of one reset; ``retries`` counts calls sent again because the
    request never arrived, ``recovered`` replies read from the outcome topic because they never came."""

    def __init__(self, node: Node, reply_s: float, warn: Callable[[str], None] | None = None,
                 meter: LinkMeter | None = None) -> None:
        self.node = node
        self.reply_s = reply_s
        self.warn = warn or node.get_logger().warning
        self.meter = meter  # counts the outcome messages received
        self.client = node.create_client(contract.RESET.type, contract.RESET.name)
        node.create_subscription(contract.RESET_OUTCOME.type, contract.RESET_OUTCOME.name, self._on_outcome,
                                 contract.RESET_OUTCOME.qos_sub)
        self._cond = threading.Condition()
        self._outcome: ResetOutcome | None = None
        self._running_seen: dict[int, int] = {}  # reset number -> the latest stamp of an outcome showing it running
        self._idle_seen: dict[int, float] = {}  # reset number -> when (our monotonic clock) it was first seen done
        self.retries = 0
        self.recovered = 0

    def _on_outcome(self, msg) -> None:
        if self.meter is not None:
            self.meter.received(msg)
        with self._cond:
            outcome = self._outcome = ResetOutcome.from_msg(msg)
            if outcome.state == "running":
                self._running_seen[outcome.reset] = outcome.stamp_ns
            else:
                self._idle_seen.setdefault(outcome.reset, time.monotonic())
            self._cond.notify_all()

    def _now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def _send(self):
        future = self.client.call_async(contract.RESET.type.Request())
        future.add_done_callback(lambda _f: self._notify())
        return future

    def _notify(self) -> None:
        with self._cond:
            self._cond.notify_all()

    def call(self, timeout_s: float, wait_s: float, offset_ns: int = 0) -> tuple[bool, str]:
        """Waits up to ``wait_s`` for the service to appear (``ServiceUnavailable``), then up to ``timeout_s`` for
        the reset's outcome, by reply or by the outcome topic (``ServiceTimeout``)."""
        if not self.client.wait_for_service(timeout_sec=wait_s):
            raise ServiceUnavailable(f"{self.client.service_name} is not available (it did not appear in {wait_s:g} s)")
        deadline = time.monotonic() + timeout_s
        sent_ns = self._now_ns() + offset_ns  # on the robot host's clock
        future = self._send()
        look_at = time.monotonic() + self.reply_s

        def ours(o: ResetOutcome) -> bool:
            """The reset started after the call was sent, or ran after it: a call that arrived joined it."""
            return o.reset > 0 and (o.started_ns >= sent_ns or self._running_seen.get(o.reset, -1) >= sent_ns)

        def ours_finished() -> ResetOutcome | None:
            o = self._outcome
            return o if o is not None and o.state == "idle" and ours(o) else None

        grace = min(1.0, self.reply_s / 2)  # a reply sent with the outcome is still on its way: wait for it
        try:
            while True:
                with self._cond:
                    self._cond.wait_for(future.done, timeout=max(0.0, min(look_at, deadline) - time.monotonic()))
                    if future.done():
                        response = future.result()
                        return bool(response.success), response.message
                    outcome = self._outcome
                    finished = ours_finished()
                    done_for = time.monotonic() - self._idle_seen.get(finished.reset, 0.0) if finished else 0.0
                if finished is not None and done_for < grace:
                    look_at = time.monotonic() + grace - done_for
                    continue
                if finished is not None:
                    self.recovered += 1
                    self.warn(f"{contract.RESET.name}'s reply was lost: reset {finished.reset}'s outcome read from "
                              f"{contract.RESET_OUTCOME.name}")
                    return finished.success, finished.message
                now = time.monotonic()
                if now >= deadline:
                    raise ServiceTimeout(f"{self.client.service_name} did not answer in {timeout_s:g} s")
                if now < look_at:
                    continue
                look_at = now + self.reply_s
                fresh = outcome is not None and outcome.stamp_ns >= sent_ns + int(self.reply_s / 2 * 1e9)
                if fresh and outcome.state == "idle" and not ours(outcome):  # no reset since the call: it was lost
                    self.client.remove_pending_request(future)
                    self.retries += 1
                    self.warn(f"{contract.RESET.name}: no reset started {self.reply_s:g} s after the call (the "
                              "request was lost): calling again")
                    sent_ns = self._now_ns() + offset_ns
                    future = self._send()
        finally:
            if not future.done():
                self.client.remove_pending_request(future)  # a late reply must not complete a forgotten call
