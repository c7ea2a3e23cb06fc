"""The learner's state on ``/learner/status`` (contract.LEARNER_STATUS), and the same line on the console.

Latched (transient-local), so an operator view that starts late sees the current state; republished at 1 Hz."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from ros_nodes import contract

_LEVELS = {"running": DiagnosticStatus.OK, "finished": DiagnosticStatus.OK, "fault": DiagnosticStatus.ERROR}


class LearnerStatus:
    def __init__(self, node, meter=None) -> None:
        """``meter``: a ``ros_nodes.link_meter.LinkMeter`` that counts every status message sent."""
        self.node = node
        self.meter = meter
        self._lock = threading.Lock()
        self._msg: DiagnosticStatus | None = None
        self.history: list[tuple[str, str]] = []
        """(state, message) of every change, in order (the run's summary counts them)."""
        self.extra: Callable[[], dict[str, Any]] | None = None
        """Values added to every publication, read afresh each time (the env's late steps, step p50 / p95)."""
        self._base: tuple[str, str, dict[str, Any]] | None = None
        self.pub = node.create_publisher(contract.LEARNER_STATUS.type, contract.LEARNER_STATUS.name,
                                         contract.LEARNER_STATUS.qos_pub)
        node.create_timer(1.0, self._republish)

    def publish(self, state: str, message: str, values: dict[str, Any] | None = None) -> None:
        if state not in contract.LEARNER_STATES:
            raise ValueError(f"unknown learner state {state!r}")
        values = dict(values or {})
        values.setdefault("action", "none")
        msg = self._build(state, message, values)
        with self._lock:
            changed = self._msg is None or (self._msg.message, self._msg.level) != (msg.message, msg.level)
            self._msg = msg
            self._base = (state, message, values)
            if changed:
                self.history.append((state, message))
        self._send(msg)
        if changed:  # the console gets each change once (the launcher prefixes it with the node's name)
            action = values["action"]
            line = f"learner {state}: {message}" + (f"; operator: {action}" if action != "none" else "")
            log = self.node.get_logger()
            # one call site per severity: rclpy refuses a call site whose severity changes between calls
            if state == "fault":
                log.error(line)
            elif msg.level == DiagnosticStatus.WARN:
                log.warning(line)
            else:
                log.info(line)

    def _build(self, state: str, message: str, values: dict[str, Any]) -> DiagnosticStatus:
        values = {**values, **(self.extra() if self.extra is not None else {})}
        msg = DiagnosticStatus(level=_LEVELS.get(state, DiagnosticStatus.WARN), name="learner", message=message,
                               hardware_id="learner")
        msg.values = [KeyValue(key="state", value=state)] + [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        return msg

    def add_values(self, values: Callable[[], dict[str, Any]]) -> None:
        """Add ``values()`` to every publication from now on, over the extra values already set (live counts such as
        env_step, which change between the state changes that publish)."""
        previous = self.extra
        self.extra = lambda: {**(previous() if previous is not None else {}), **values()}

    def hook(self, state: str, message: str, values: dict[str, Any]) -> None:
        """Workspace.status_hooks signature."""
        self.publish(state, message, values)

    def _republish(self) -> None:
        with self._lock:
            base = self._base
        if base is not None:  # the same state, with the extra values as they are now
            msg = self._build(*base)
            with self._lock:
                if self._base is base:
                    self._msg = msg
            self._send(msg)

    def _send(self, msg: DiagnosticStatus) -> None:
        self.pub.publish(msg)
        if self.meter is not None:
            self.meter.sent(msg)
