"""The remote-local split's messages and the bookkeeping that makes every transition arrive exactly once.

Robot host to learner host, in order: *items*, each numbered (``seq``) within one actor process
(``incarnation``): ``reset`` (an episode's first observation), ``step`` (action, reward, next observation,
terminated, truncated), ``cut`` (the episode in flight ended by a fault or a stop: no transition) and ``eval`` (the
returns of an evaluation the learner asked for). The actor keeps each item in its ``Outbox`` until the learner
acknowledges it, and sends the oldest unacknowledged ones again when acknowledgements stop coming (a link cut
longer than DDS's own reliability covers). The learner's ``Inbox`` takes them in order, each once: a duplicate is
dropped; an item that overtook a lost one waits in the inbox (up to ``early_max`` of them) while the
acknowledgement says there is a gap, and the actor sends the one missing item again at once (selective repeat: a
lost item costs one round trip, not the items sent after it). A gap that cannot be filled only ever means items
that the actor no longer holds (the learner resumed from an older
checkpoint than the actor's acknowledged items, or the actor restarted): then the episode in flight is dropped and
the inbox starts again at the next reset.

Learner host to robot host: the *policy* (the run's agent configuration, what the actor should do: act uniformly
or from the policy, the weights of the actor network when there are any, the latest evaluation request, whether
the run finished) and *acks* (the last item applied and the learner's counts).
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from sslrl_core.remote.wire import WireError, pack, unpack

ITEM_KINDS = ("reset", "step", "cut", "eval")
POLICY_DTYPES = {"float16": np.float16, "float32": np.float32}


@dataclass
class Item:
    """One message of the actor's stream (see the module's docstring)."""

    kind: str
    incarnation: str = ""
    seq: int = 0
    first_held: int = 0
    """The oldest seq the actor still held when it sent this: anything older is gone for good."""
    obs: np.ndarray | None = None
    action: np.ndarray | None = None
    reward: float = 0.0
    terminated: bool = False
    truncated: bool = False
    info: dict[str, Any] = field(default_factory=dict)


def encode_item(item: Item) -> bytes:
    if item.kind not in ITEM_KINDS:
        raise ValueError(f"item kind {item.kind!r}: expected one of {', '.join(ITEM_KINDS)}")
    header = {"kind": item.kind, "incarnation": item.incarnation, "seq": item.seq, "first_held": item.first_held,
              "reward": float(item.reward), "terminated": bool(item.terminated), "truncated": bool(item.truncated),
              "info": item.info}
    arrays = {k: v for k, v in (("obs", item.obs), ("action", item.action)) if v is not None}
    return pack(header, arrays)


def decode_item(data: bytes) -> Item:
    header, arrays = unpack(data)
    try:
        item = Item(kind=str(header["kind"]), incarnation=str(header["incarnation"]), seq=int(header["seq"]),
                    first_held=int(header["first_held"]), obs=arrays.get("obs"), action=arrays.get("action"),
                    reward=float(header["reward"]), terminated=bool(header["terminated"]),
                    truncated=bool(header["truncated"]), info=dict(header.get("info") or {}))
    except (KeyError, TypeError, ValueError) as exc:
        raise WireError(f"corrupt transition item ({exc})") from None
    needs = {"reset": ("obs",), "step": ("obs", "action"), "cut": (), "eval": ()}.get(item.kind)
    if needs is None:
        raise WireError(f"unknown transition item kind {item.kind!r}")
    missing = [name for name in needs if getattr(item, name) is None]
    if missing or item.seq < 1:
        raise WireError(f"{item.kind} item {item.seq} lacks {', '.join(missing) or 'a sequence number'}")
    return item


@dataclass
class Policy:
    """What the learner tells the actor; ``weights`` is None until the learner has a policy worth acting on."""

    run: dict[str, Any]
    """agent (the AgentConfig as a dict), obs_shape, action_dim, frame_stack, seed, steps: fixed for the run."""
    version: int = 0
    """The learner's update count when the weights were taken."""
    env_steps: int = 0
    finished: bool = False
    eval_request: dict[str, Any] | None = None
    """{"id", "step", "episodes"}: run that many deterministic episodes at the next episode boundary."""
    weights: dict[str, np.ndarray] | None = None


def encode_policy(policy: Policy, dtype: str = "float16") -> bytes:
    """``dtype``: the weights on the wire (float16 halves the bytes; the actor computes in float32 either way)."""
    wire_dtype = POLICY_DTYPES[dtype]
    header = {"run": policy.run, "version": policy.version, "env_steps": policy.env_steps,
              "finished": policy.finished, "eval_request": policy.eval_request,
              "has_weights": policy.weights is not None}
    arrays = {f"w/{k}": np.asarray(v, dtype=wire_dtype) for k, v in (policy.weights or {}).items()}
    return pack(header, arrays)


def decode_policy(data: bytes) -> Policy:
    header, arrays = unpack(data)
    try:
        weights = {k[2:]: v for k, v in arrays.items() if k.startswith("w/")} if header["has_weights"] else None
        return Policy(run=dict(header["run"]), version=int(header["version"]), env_steps=int(header["env_steps"]),
                      finished=bool(header["finished"]), eval_request=header.get("eval_request"), weights=weights)
    except (KeyError, TypeError, ValueError) as exc:
        raise WireError(f"corrupt policy message ({exc})") from None


def encode_ack(incarnation: str, seq: int, values: dict[str, Any]) -> bytes:
    return pack({"incarnation": incarnation, "seq": int(seq), **values})


def decode_ack(data: bytes) -> dict[str, Any]:
    header, _ = unpack(data)
    if "seq" not in header or "incarnation" not in header:
        raise WireError("an acknowledgement without incarnation and seq")
    return header


class Outbox:
    """The actor's items not yet acknowledged, oldest first, at most ``capacity`` of them (the actor waits when it
    is full rather than drop one). ``resend_due`` gives the oldest ones again when acknowledgements have not moved
    for ``resend_s``."""

    def __init__(self, incarnation: str, capacity: int, resend_s: float = 1.0, resend_batch: int = 16) -> None:
        if capacity < 1:
            raise ValueError("outbox capacity must be >= 1")
        self.incarnation = incarnation
        self.capacity = capacity
        self.resend_s = resend_s
        self.resend_batch = resend_batch
        self._items: deque[Item] = deque()
        self.next_seq = 1
        self.acked = 0
        self.resent = 0
        self._progress_t = time.monotonic()
        self._resend_t = 0.0
        self._gap_resent: tuple[int, float] | None = None  # (seq, when) of the last item resent for a gap

    def __len__(self) -> int:
        return len(self._items)

    @property
    def full(self) -> bool:
        return len(self._items) >= self.capacity

    @property
    def first_held(self) -> int:
        return self._items[0].seq if self._items else self.next_seq

    def put(self, item: Item) -> bytes:
        """Number ``item``, keep its bytes and return them (to send now)."""
        item.incarnation, item.seq = self.incarnation, self.next_seq
        if not self._items:
            self._progress_t = time.monotonic()  # the wait for an ack starts with the first unacknowledged item
        self._items.append(item)
        self.next_seq += 1
        return self._encode(item)

    def _encode(self, item: Item) -> bytes:
        item.first_held = self.first_held  # as of now: a resent item tells the learner what is gone for good
        return encode_item(item)

    def ack(self, incarnation: str, seq: int) -> None:
        if incarnation != self.incarnation or seq <= self.acked:
            return
        self.acked = seq
        while self._items and self._items[0].seq <= seq:
            self._items.popleft()
        self._progress_t = time.monotonic()

    def resend_gap(self, now: float | None = None) -> list[bytes]:
        """The oldest held item again, at once: the learner holds later items and misses this one (its ack says
        ``gap``). The same item at most once per ``resend_s / 4`` (acks keep saying so until it arrives)."""
        now = time.monotonic() if now is None else now
        if not self._items:
            return []
        oldest = self._items[0]
        if self._gap_resent is not None and self._gap_resent[0] == oldest.seq and \
                now - self._gap_resent[1] < self.resend_s / 4:
            return []
        self._gap_resent = (oldest.seq, now)
        self.resent += 1
        return [self._encode(oldest)]

    def resend_due(self, now: float | None = None) -> list[bytes]:
        now = time.monotonic() if now is None else now
        if not self._items or now - self._progress_t < self.resend_s or now - self._resend_t < self.resend_s:
            return []
        self._resend_t = now
        batch = [self._encode(item) for item in list(self._items)[:self.resend_batch]]
        self.resent += len(batch)
        return batch


class Inbox:
    """The learner's side of the stream: ``accept(item)`` gives the items to apply now, in order, once each
    (``admit`` decides for one item that arrived in order)."""

    def __init__(self, early_max: int = 1024) -> None:
        self.early_max = early_max
        self._early: dict[int, Item] = {}
        """Items that overtook a lost one, by seq, until it comes again (not checkpointed: the actor holds them)."""
        self.incarnation = ""
        self._retired: deque[str] = deque(maxlen=16)
        """Earlier actor processes: a late item of theirs is a duplicate, never a new stream."""
        self.last_seq = 0
        self.need_reset = True
        """Items are dropped until the next reset (at the start, and after a gap that cannot be filled)."""
        self.duplicates = 0
        self.dropped = 0
        """Items dropped because the episode they belonged to was partly lost (see the module's docstring)."""

    @property
    def gap(self) -> bool:
        """Items wait behind a missing one (the ack says so: the actor resends it at once)."""
        return bool(self._early)

    def accept(self, item: Item) -> list[Item]:
        """The items to apply now: ``item`` when it comes in order, then the ones that waited behind it."""
        if item.incarnation != self.incarnation and item.incarnation not in self._retired:
            self._early.clear()
        if self.admit(item):
            ready = [item]
        else:
            ready = []
            if item.incarnation == self.incarnation and item.seq > self.last_seq + 1 and \
                    item.first_held <= self.last_seq + 1:  # it overtook an item the actor still holds
                if item.seq in self._early:
                    self.duplicates += 1
                elif len(self._early) < self.early_max:
                    self._early[item.seq] = item
        while (following := self._early.pop(self.last_seq + 1, None)) is not None:
            if self.admit(following):
                ready.append(following)
        if self._early and min(self._early) <= self.last_seq:  # passed by a jump over items gone for good
            self._early = {seq: it for seq, it in self._early.items() if seq > self.last_seq}
        return ready

    def admit(self, item: Item) -> bool:
        if item.incarnation in self._retired:  # delayed on the way from an actor process that has been replaced
            self.duplicates += 1
            return False
        if item.incarnation != self.incarnation:  # a new actor process: start at its oldest held item
            if self.incarnation:
                self._retired.append(self.incarnation)
            self.incarnation, self.last_seq, self.need_reset = item.incarnation, item.first_held - 1, True
        if item.seq <= self.last_seq:
            self.duplicates += 1
            return False
        if item.seq > self.last_seq + 1:
            if item.first_held <= self.last_seq + 1:
                return False  # it overtook items the actor still holds: they come again, then this one
            self.dropped += item.first_held - 1 - self.last_seq  # gone for good from the actor's outbox
            self.last_seq, self.need_reset = item.first_held - 1, True
            if item.seq > self.last_seq + 1:
                return False
        self.last_seq = item.seq
        if self.need_reset and item.kind in ("step", "cut"):
            self.dropped += item.kind == "step"  # a transition of an episode whose start was lost
            return False
        if item.kind == "reset":
            self.need_reset = False
        return True

    def state_dict(self) -> dict[str, Any]:
        return {"incarnation": self.incarnation, "last_seq": self.last_seq, "need_reset": self.need_reset,
                "duplicates": self.duplicates, "dropped": self.dropped, "retired": list(self._retired)}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.incarnation = str(state["incarnation"])
        self.last_seq = int(state["last_seq"])
        self.need_reset = bool(state["need_reset"])
        self.duplicates = int(state.get("duplicates", 0))
        self.dropped = int(state.get("dropped", 0))
        self._retired = deque((str(i) for i in state.get("retired", [])), maxlen=self._retired.maxlen)
