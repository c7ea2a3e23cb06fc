"""JPEG ``sensor_msgs/CompressedImage`` of a camera's raw frames, for viewing across a link.

Two raw 640x480 cameras at 30 Hz are 442 Mbit/s; JPEG at quality 80 is about 2 MB/s for both. The camera node
and the twin offer every raw frame they publish; a frame is encoded (OpenCV ``cv2.imencode``) only when
``jpeg_rate_hz`` says one is due and someone subscribes, so a stack nobody watches pays nothing. The topic is
``/<camera>/image_raw/compressed`` (image_transport's name), reliable and keep-last 1 (``contract.LINK_IMAGE_QOS``):
complete frames on a lossy link, and a slow link skips frames instead of queueing them.
"""

from __future__ import annotations

import time
from typing import Any

import cv2
import numpy as np
from sensor_msgs.msg import CompressedImage

from ros_nodes import contract
from sslrl_core.settings import setting


def jpeg_quality_setting() -> Any:
    return setting(80, help="JPEG quality of /<camera>/image_raw/compressed (OpenCV's 1 to 100)", low=1, high=100,
                   flag=None)


def jpeg_rate_setting(default: float, note: str = "") -> Any:
    return setting(default, help=f"JPEG frames per second per camera on /<camera>/image_raw/compressed, encoded "
                                 f"only while someone subscribes (0: off){note}", unit="Hz", low=0, flag=None)


def encode_jpeg(rgb: np.ndarray, quality: int) -> bytes:
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"OpenCV could not encode a {rgb.shape} frame as JPEG")
    return data.tobytes()


def decode_jpeg(msg: CompressedImage) -> np.ndarray:
    """HxWx3 uint8 RGB of a CompressedImage (any format OpenCV reads)."""
    bgr = cv2.imdecode(np.frombuffer(bytes(msg.data), np.uint8), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ValueError(f"cannot decode a {msg.format!r} CompressedImage of {len(msg.data)} bytes")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


class JpegPublisher:
    """``/<camera>/image_raw/compressed`` of ``node``: ``offer(rgb, stamp, frame_id)`` with each raw frame."""

    def __init__(self, node, camera: str, quality: int, rate_hz: float) -> None:
        topic = contract.image_compressed(camera)
        self.pub = node.create_publisher(topic.type, topic.name, topic.qos_pub)
        self.quality, self.rate_hz = quality, rate_hz
        self._next = 0.0
        self.published = 0

    def offer(self, rgb: np.ndarray, stamp, frame_id: str) -> bool:
        """Encode and publish ``rgb`` if one is due and someone listens; True if it was published."""
        now = time.monotonic()
        if self.rate_hz <= 0 or now < self._next or self.pub.get_subscription_count() == 0:
            return False
        self._next = now + 1.0 / self.rate_hz
        msg = CompressedImage(format="jpeg")
        msg.header.stamp, msg.header.frame_id = stamp, frame_id
        msg.data = encode_jpeg(rgb, self.quality)
        self.pub.publish(msg)
        self.published += 1
        return True
