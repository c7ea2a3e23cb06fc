"""A camera topic as a ``calibration.interfaces.CameraSource``: ``grab()`` returns the first frame stamped
after the call, so a routine never reads a frame taken before the arm stopped."""

from __future__ import annotations

import threading
import time

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from ros_nodes import contract
from ros_nodes.images import from_msg


class RosCamera:
    def __init__(self, node: Node, camera: str, small: bool = False, timeout_s: float = 10.0) -> None:
        topic = contract.image_small(camera) if small else contract.image_raw(camera)
        self.node = node
        self.camera = camera
        self.timeout_s = timeout_s
        self._cond = threading.Condition()
        self._latest = None
        node.create_subscription(topic.type, topic.name, self._on_image, topic.qos_sub,
                                 callback_group=ReentrantCallbackGroup())

    def _on_image(self, msg) -> None:
        with self._cond:
            self._latest = msg
            self._cond.notify_all()

    def grab_after(self, since_ns: int, timeout_s: float | None = None):
        """(frame, stamp_ns) of the first message stamped after ``since_ns``."""
        timeout_s = self.timeout_s if timeout_s is None else timeout_s
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self._latest is None or contract.stamp_to_ns(self._latest.header.stamp) <= since_ns:
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise TimeoutError(f"no frame from camera {self.camera!r} within {timeout_s:.1f} s: "
                                       "is its node running and publishing?")
                self._cond.wait(remaining)
            msg = self._latest
        return np.array(from_msg(msg)), contract.stamp_to_ns(msg.header.stamp)

    def grab(self) -> np.ndarray:
        return self.grab_after(contract.stamp_to_ns(self.node.get_clock().now().to_msg()))[0]
