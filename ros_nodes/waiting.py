"""Waiting for messages that callbacks deliver from the executor's thread: one condition, predicates, timeouts."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from typing import TypeVar

T = TypeVar("T")


class Mailbox:
    """Callbacks ``update`` under the lock; waiters block on ``wait`` until their predicate returns non-None."""

    def __init__(self, timeout_error: type[Exception] = TimeoutError) -> None:
        self.cond = threading.Condition()
        self.timeout_error = timeout_error

    def update(self, change: Callable[[], None]) -> None:
        with self.cond:
            change()
            self.cond.notify_all()

    def wait(self, predicate: Callable[[], T | None], timeout_s: float, what: str) -> T:
        deadline = time.monotonic() + timeout_s
        with self.cond:
            while True:
                value = predicate()
                if value is not None:
                    return value
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise self.timeout_error(f"timed out after {timeout_s:.1f} s waiting for {what}")
                self.cond.wait(remaining)
