"""numpy <-> sensor_msgs/Image without cv_bridge (zero-copy reads, the fast array path for writes)."""

from __future__ import annotations

import array
import sys

import numpy as np
from sensor_msgs.msg import Image

ENCODINGS = {"rgb8": 3, "bgr8": 3, "mono8": 1}


def to_msg(frame: np.ndarray, stamp, frame_id: str, encoding: str = "rgb8") -> Image:
    frame = np.ascontiguousarray(frame)
    if frame.dtype != np.uint8 or frame.ndim != 3 or frame.shape[2] != ENCODINGS.get(encoding, -1):
        raise ValueError(f"{encoding} images must be HxWx{ENCODINGS.get(encoding)} uint8, got {frame.dtype} "
                         f"{frame.shape}")
    msg = Image()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.height, msg.width = frame.shape[:2]
    msg.encoding = encoding
    msg.is_bigendian = int(sys.byteorder == "big")
    msg.step = frame.strides[0]
    msg.data = array.array("B", frame.tobytes())  # array.array is the fast path; never assign an ndarray
    return msg


def from_msg(msg: Image, expect: str = "rgb8") -> np.ndarray:
    """HxWx3 uint8 RGB view of the message (bgr8 is converted); other encodings raise a clear error."""
    if msg.encoding not in ("rgb8", "bgr8"):
        raise ValueError(f"expected an rgb8 or bgr8 image, got encoding {msg.encoding!r} ({msg.width}x{msg.height})")
    channels = 3
    if msg.step < msg.width * channels or len(msg.data) < msg.step * msg.height:
        raise ValueError(f"malformed image: step {msg.step}, width {msg.width}, height {msg.height}, "
                         f"{len(msg.data)} bytes")
    rows = np.frombuffer(msg.data, np.uint8, count=msg.step * msg.height).reshape(msg.height, msg.step)
    image = rows[:, : msg.width * channels].reshape(msg.height, msg.width, channels)
    if msg.encoding != expect:
        image = image[..., ::-1]
    return image
