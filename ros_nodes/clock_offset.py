"""The learner host's clock against the robot host's, measured as NTP does (RFC 5905's on-wire exchange).

The learner sends a probe stamped t1 (its clock) on CLOCK_PROBE; the robot host's launcher stamps its arrival t2
and its answer t3 (the robot's clock) on CLOCK_REPLY; the learner stamps the answer's arrival t4. Then

    offset = ((t2 - t1) + (t3 - t4)) / 2     (robot clock - learner clock)
    delay  = (t4 - t1) - (t3 - t2)           (the round trip on the wire)

and the offset is off by at most delay / 2. Of several probes the one with the smallest delay is kept (the least
queued, so the most symmetric), as NTP's clock filter does. A robot stamp compared with a learner time ``t`` is
compared with ``t + offset``.

The pip wheels build no custom interfaces, so the exchange is a topic pair of standard messages:
``std_msgs/Header`` (stamp t1, frame_id the probe's id) and ``sensor_msgs/TimeReference`` (header.stamp t3,
header.frame_id the probe's id, time_ref t2, source the robot host's name).
"""

from __future__ import annotations

import socket
import threading
import time
from dataclasses import dataclass

WARN_OFFSET_S = 0.005
"""Above this the learner warns: frame stamps are compared across the hosts' clocks (run NTP / chrony on both)."""
REFUSE_OFFSET_S = 0.05
"""Above this the learner refuses to start unless told (``allow_clock_offset``): a step's frames would be
matched to the wrong pose."""


@dataclass(frozen=True)
class ClockSample:
    """One four-timestamp exchange, nanoseconds: t1 and t4 on the learner's clock, t2 and t3 on the robot's."""

    t1: int
    t2: int
    t3: int
    t4: int

    @property
    def offset_ns(self) -> float:
        return ((self.t2 - self.t1) + (self.t3 - self.t4)) / 2.0

    @property
    def delay_ns(self) -> int:
        return (self.t4 - self.t1) - (self.t3 - self.t2)


@dataclass(frozen=True)
class ClockOffset:
    """The measured offset (robot - learner) and its bound, in seconds, from ``samples`` exchanges."""

    offset_s: float
    delay_s: float
    samples: int
    host: str = ""

    @property
    def error_bound_s(self) -> float:
        return self.delay_s / 2.0

    @property
    def offset_ns(self) -> int:
        return round(self.offset_s * 1e9)

    def describe(self) -> str:
        where = f" to {self.host}" if self.host else ""
        return (f"clock offset{where}: {self.offset_s * 1e3:+.3f} ms (robot - learner, +- "
                f"{self.error_bound_s * 1e3:.3f} ms; round trip {self.delay_s * 1e3:.3f} ms, best of "
                f"{self.samples})")


def best_offset(samples: list[ClockSample], host: str = "") -> ClockOffset:
    """The offset of the sample with the smallest round trip (NTP's clock filter)."""
    if not samples:
        raise ValueError("no clock samples")
    best = min(samples, key=lambda s: s.delay_ns)
    return ClockOffset(best.offset_ns / 1e9, max(0, best.delay_ns) / 1e9, len(samples), host)


def check_offset(offset: ClockOffset, allow: bool) -> str | None:
    """None when the clocks agree well enough; a warning line between WARN_OFFSET_S and REFUSE_OFFSET_S (or above
    it when ``allow``); a ValueError (one line, with the fix) above REFUSE_OFFSET_S. Only the part of the offset
    beyond its error bound counts: two clocks that may agree are not accused (the offset is applied either way)."""
    size = abs(offset.offset_s) - offset.error_bound_s
    if size <= WARN_OFFSET_S:
        return None
    fix = "synchronise both hosts' clocks (chrony or systemd-timesyncd against the same server)"
    if size > REFUSE_OFFSET_S and not allow:
        raise ValueError(f"{offset.describe()}: over {REFUSE_OFFSET_S * 1e3:g} ms, frames would be matched to the "
                         f"wrong pose; {fix}, or start with --allow-clock-offset (learner.allow_clock_offset=true) "
                         "to apply the offset anyway")
    return f"{offset.describe()}: over {WARN_OFFSET_S * 1e3:g} ms (applied to every stamp from the robot host); {fix}"


# ------------------------------------------------------------------------------------------------ over ROS
def serve_clock(node, clock_ns=time.time_ns) -> None:
    """Answer clock probes from ``node`` (the robot host's launcher): t2 on arrival, t3 just before sending, both
    read from ``clock_ns`` (the wall clock that the nodes stamp with)."""
    from sensor_msgs.msg import TimeReference

    from ros_nodes import contract

    publisher = node.create_publisher(contract.CLOCK_REPLY.type, contract.CLOCK_REPLY.name,
                                      contract.CLOCK_REPLY.qos_pub)
    host = socket.gethostname()

    def on_probe(msg) -> None:
        t2 = clock_ns()
        reply = TimeReference()
        reply.header.frame_id = msg.frame_id
        reply.time_ref = _to_stamp(t2)
        reply.source = host
        reply.header.stamp = _to_stamp(clock_ns())
        publisher.publish(reply)

    node.create_subscription(contract.CLOCK_PROBE.type, contract.CLOCK_PROBE.name, on_probe,
                             contract.CLOCK_PROBE.qos_sub)


def _to_stamp(ns: int):
    from builtin_interfaces.msg import Time

    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class ClockProbe:
    """The learner's side, on a node that spins elsewhere (the env's executor thread)."""

    def __init__(self, node) -> None:
        from ros_nodes import contract

        self.node = node
        self._cond = threading.Condition()
        self._sent: dict[str, int] = {}
        self._samples: list[ClockSample] = []
        self._host = ""
        self._publisher = node.create_publisher(contract.CLOCK_PROBE.type, contract.CLOCK_PROBE.name,
                                                contract.CLOCK_PROBE.qos_pub)
        node.create_subscription(contract.CLOCK_REPLY.type, contract.CLOCK_REPLY.name, self._on_reply,
                                 contract.CLOCK_REPLY.qos_sub)

    def _on_reply(self, msg) -> None:
        from ros_nodes.contract import stamp_to_ns

        t4 = time.time_ns()
        with self._cond:
            t1 = self._sent.pop(msg.header.frame_id, None)
            if t1 is None:
                return  # an answer to another learner's probe, or a late duplicate
            self._samples.append(ClockSample(t1, stamp_to_ns(msg.time_ref), stamp_to_ns(msg.header.stamp), t4))
            self._host = msg.source
            self._cond.notify_all()

    def measure(self, timeout_s: float, wanted: int = 8, good_delay_s: float = 0.002, most: int = 64,
                interval_s: float = 0.02) -> ClockOffset | None:
        """Probe every ``interval_s`` until ``wanted`` answers came back (the first ones may be lost while
        discovery completes) and one of them made the round trip within ``good_delay_s`` (on a loaded host a
        callback runs late and the exchange is lopsided: more probes find a clean one), or ``most`` answers came
        back, or ``timeout_s`` passed; None when nothing answered."""
        from std_msgs.msg import Header

        deadline = time.monotonic() + timeout_s
        probe = 0
        while time.monotonic() < deadline:
            with self._cond:
                n = len(self._samples)
                best = min((s.delay_ns for s in self._samples), default=None)
                if n >= most or (n >= wanted and best <= good_delay_s * 1e9):
                    break
            probe += 1
            key = f"{id(self):x}-{probe}"
            msg = Header(frame_id=key)
            with self._cond:
                t1 = time.time_ns()
                self._sent[key] = t1
            msg.stamp = _to_stamp(t1)
            self._publisher.publish(msg)
            with self._cond:
                self._cond.wait(interval_s)
        with self._cond:
            samples, host = list(self._samples), self._host
        return best_offset(samples, host) if samples else None
