"""Both ends of the remote-local link in one process, in memory: the actor's and the learner's halves run in two
threads of one program (the tests, ``benchmarks/bench_remote_learning.py``). It can lose, duplicate and cut like
a bad network, so the exactly-once stream is exercised without one."""

from __future__ import annotations

import threading
from collections import deque

import numpy as np

from sslrl_core.remote.protocol import Policy, decode_ack, decode_policy


class MemoryLink:
    """Drops ``loss`` of the items and acknowledgements, duplicates ``dup`` of the items, and delivers nothing
    while ``cut`` is set (the policy included). Satisfies ``ActorLink`` and ``LearnerLink``."""

    def __init__(self, loss: float = 0.0, dup: float = 0.0, seed: int = 0) -> None:
        if not (0.0 <= loss < 1.0 and 0.0 <= dup < 1.0):
            raise ValueError(f"loss and dup must be in [0, 1), got {loss} and {dup}")
        self.rng = np.random.default_rng(seed)
        self.loss, self.dup, self.cut = loss, dup, False
        self.cond = threading.Condition()
        self.items: deque[bytes] = deque()
        self.acks: deque[bytes] = deque()
        self.policy: bytes | None = None
        self._decoded: tuple[bytes, Policy] | None = None
        self.sent = 0
        self.bytes_sent = 0
        self.policy_bytes = 0

    def _lost(self) -> bool:
        return self.cut or self.rng.random() < self.loss

    # --- the actor's side -------------------------------------------------------------------------------
    def send(self, data: bytes) -> None:
        with self.cond:
            self.sent += 1
            self.bytes_sent += len(data)
            if self._lost():
                return
            self.items.append(data)
            if self.rng.random() < self.dup:
                self.items.append(data)
            self.cond.notify_all()

    def latest_policy(self) -> Policy | None:
        with self.cond:
            data = self.policy
        if data is None:
            return None
        if self._decoded is None or self._decoded[0] is not data:
            self._decoded = (data, decode_policy(data))
        return self._decoded[1]

    def take_acks(self) -> list[dict]:
        with self.cond:
            acks, self.acks = list(self.acks), deque()
        return [decode_ack(a) for a in acks]

    # --- the learner's side -----------------------------------------------------------------------------
    def receive(self, timeout_s: float) -> list[bytes]:
        with self.cond:
            self.cond.wait_for(lambda: self.items, timeout=timeout_s)
            items, self.items = list(self.items), deque()
        return items

    def publish_policy(self, data: bytes) -> None:
        if not self.cut:
            with self.cond:
                self.policy = data
                self.policy_bytes += len(data)

    def acknowledge(self, data: bytes) -> None:
        if not self._lost():
            with self.cond:
                self.acks.append(data)

    def flush(self, timeout_s: float) -> bool:
        return not self.cut
