"""Bytes per second each way through one process's ROS link: what the learner (or the remote-local actor)
receives and publishes, over a sliding window of a few seconds, for ``/learner/status`` and ``sslrl status``.

Each message counts its serialized (CDR) size, ``rclpy.serialization.serialize_message``: the payload DDS
carries, without the RTPS and UDP headers (a few per cent on a 1400-byte fragment)."""

from __future__ import annotations

import threading
import time
from collections import deque
from collections.abc import Callable

from rclpy.serialization import serialize_message


def message_size(msg) -> int:
    """The serialized size of a ROS message, in bytes."""
    return len(serialize_message(msg))


class LinkMeter:
    """``received(msg)`` and ``sent(msg)`` from any thread; ``rates()`` -> ``{"rx_bytes_per_s", "tx_bytes_per_s"}``
    over the last ``window_s`` (over the time since the meter started while that is shorter, at least 1 s)."""

    def __init__(self, window_s: float = 3.0, clock: Callable[[], float] = time.monotonic) -> None:
        if window_s <= 0:
            raise ValueError(f"window_s must be > 0, got {window_s}")
        self.window_s = window_s
        self._clock = clock
        self._start = clock()
        self._lock = threading.Lock()
        self._rx: deque[tuple[float, int]] = deque()
        self._tx: deque[tuple[float, int]] = deque()
        self.rx_bytes = 0  # totals since the start
        self.tx_bytes = 0

    def received(self, msg) -> None:
        self._add(self._rx, message_size(msg), "rx_bytes")

    def sent(self, msg) -> None:
        self._add(self._tx, message_size(msg), "tx_bytes")

    def count_received(self, size: int) -> None:
        """A payload of ``size`` bytes received (where serializing it again would cost more than it tells)."""
        self._add(self._rx, int(size), "rx_bytes")

    def count_sent(self, size: int) -> None:
        self._add(self._tx, int(size), "tx_bytes")

    def _add(self, samples: deque, size: int, total: str) -> None:
        now = self._clock()
        with self._lock:
            samples.append((now, size))
            setattr(self, total, getattr(self, total) + size)
            self._trim(samples, now)

    def _trim(self, samples: deque, now: float) -> None:
        while samples and samples[0][0] < now - self.window_s:
            samples.popleft()

    def rates(self) -> dict[str, float]:
        now = self._clock()
        span = min(self.window_s, max(now - self._start, 1.0))
        with self._lock:
            for samples in (self._rx, self._tx):
                self._trim(samples, now)
            rx, tx = sum(s for _, s in self._rx), sum(s for _, s in self._tx)
        return {"rx_bytes_per_s": rx / span, "tx_bytes_per_s": tx / span}


def format_rate(bytes_per_s: float) -> str:
    """612 kB/s, 1.2 kB/s, 35 B/s, 2.1 MB/s (SI prefixes)."""
    for scale, unit in ((1e6, "MB/s"), (1e3, "kB/s")):
        if bytes_per_s >= scale:
            value = bytes_per_s / scale
            return f"{value:.1f} {unit}" if value < 10 else f"{value:.0f} {unit}"
    return f"{bytes_per_s:.0f} B/s"
