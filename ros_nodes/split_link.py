"""The remote-local split's transport: ``sslrl_core.remote``'s messages as ``std_msgs/UInt8MultiArray`` on the
``/split/*`` topics (``ros_nodes.contract``). Callbacks run on the node's executor thread; the loops take what they
received without waiting on the link."""

from __future__ import annotations

import threading
from collections import deque
from typing import Any

from rclpy.duration import Duration
from std_msgs.msg import UInt8MultiArray

from ros_nodes import contract
from ros_nodes.link_meter import LinkMeter
from sslrl_core.remote.protocol import Policy, decode_ack, decode_policy
from sslrl_core.remote.wire import WireError


def _message(data: bytes) -> UInt8MultiArray:
    msg = UInt8MultiArray()
    msg.data = data
    return msg


class _Counted:
    """Bytes of payload each way: totals, and ``meter``'s rates over its last seconds (for /learner/status)."""

    def __init__(self) -> None:
        self.corrupt = 0
        self.meter = LinkMeter()

    @property
    def bytes_in(self) -> int:
        return self.meter.rx_bytes

    @property
    def bytes_out(self) -> int:
        return self.meter.tx_bytes


class RosActorLink(_Counted):
    """The robot host's end: publishes items, keeps the newest policy and the acknowledgements."""

    def __init__(self, node) -> None:
        super().__init__()
        self.node = node
        self._lock = threading.Lock()
        self._policy: Policy | None = None
        self._acks: deque[dict[str, Any]] = deque(maxlen=1000)
        self._items = node.create_publisher(contract.SPLIT_ITEMS.type, contract.SPLIT_ITEMS.name,
                                            contract.SPLIT_ITEMS.qos_pub)
        node.create_subscription(contract.SPLIT_POLICY.type, contract.SPLIT_POLICY.name, self._on_policy,
                                 contract.SPLIT_POLICY.qos_sub)
        node.create_subscription(contract.SPLIT_ACKS.type, contract.SPLIT_ACKS.name, self._on_ack,
                                 contract.SPLIT_ACKS.qos_sub)

    def send(self, data: bytes) -> None:
        self.meter.count_sent(len(data))
        self._items.publish(_message(data))

    def _on_policy(self, msg) -> None:
        data = msg.data.tobytes()
        self.meter.count_received(len(data))
        try:
            policy = decode_policy(data)
        except WireError as exc:
            self.corrupt += 1
            self.node.get_logger().error(f"dropped a corrupt policy message from the learner host: {exc}")
            return
        with self._lock:
            self._policy = policy

    def _on_ack(self, msg) -> None:
        data = msg.data.tobytes()
        self.meter.count_received(len(data))
        try:
            ack = decode_ack(data)
        except WireError as exc:
            self.corrupt += 1
            self.node.get_logger().error(f"dropped a corrupt acknowledgement from the learner host: {exc}")
            return
        with self._lock:
            self._acks.append(ack)

    def latest_policy(self) -> Policy | None:
        with self._lock:
            return self._policy

    def take_acks(self) -> list[dict[str, Any]]:
        with self._lock:
            acks = list(self._acks)
            self._acks.clear()
        return acks


class RosLearnerLink(_Counted):
    """The learner host's end: queues the items received, publishes the policy and the acknowledgements."""

    def __init__(self, node) -> None:
        super().__init__()
        self._cond = threading.Condition()
        self._received: deque[bytes] = deque()
        self._policy = node.create_publisher(contract.SPLIT_POLICY.type, contract.SPLIT_POLICY.name,
                                             contract.SPLIT_POLICY.qos_pub)
        self._acks = node.create_publisher(contract.SPLIT_ACKS.type, contract.SPLIT_ACKS.name,
                                           contract.SPLIT_ACKS.qos_pub)
        node.create_subscription(contract.SPLIT_ITEMS.type, contract.SPLIT_ITEMS.name, self._on_item,
                                 contract.SPLIT_ITEMS.qos_sub)

    def _on_item(self, msg) -> None:
        data = msg.data.tobytes()
        with self._cond:
            self.meter.count_received(len(data))
            self._received.append(data)
            self._cond.notify_all()

    def receive(self, timeout_s: float) -> list[bytes]:
        with self._cond:
            if not self._received and timeout_s > 0:
                self._cond.wait(timeout_s)
            items = list(self._received)
            self._received.clear()
        return items

    def publish_policy(self, data: bytes) -> None:
        self.meter.count_sent(len(data))
        self._policy.publish(_message(data))

    def acknowledge(self, data: bytes) -> None:
        self.meter.count_sent(len(data))
        self._acks.publish(_message(data))

    def flush(self, timeout_s: float) -> bool:
        """Every policy and acknowledgement published has been acknowledged by the robot host's reader (DDS
        reliability), or False after ``timeout_s``."""
        deadline = Duration(seconds=timeout_s)
        return self._policy.wait_for_all_acked(deadline) and self._acks.wait_for_all_acked(Duration(seconds=1))
