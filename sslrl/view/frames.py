"""Camera frames to JPEG without ever slowing the stack: the ROS callback only swaps the newest frame into a
slot (O(1), never blocks); one encoder thread takes whatever is newest, at most ``rate_hz`` per stream and only
while a viewer subscribes, and drops everything in between. Nothing queues."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import cv2
import numpy as np


def encode_jpeg(rgb: np.ndarray, quality: int = 80) -> bytes:
    """RGB (HxWx3) or mono (HxW) uint8 -> JPEG bytes."""
    image = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR) if rgb.ndim == 3 else rgb
    ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise ValueError(f"JPEG encoding failed for an image of shape {rgb.shape}")
    return data.tobytes()


@dataclass
class _Stream:
    to_image: Callable[[object], np.ndarray]  # message -> RGB or mono array (called on the encoder thread)
    publish: Callable[[bytes, object], None]   # (jpeg, message) -> log to the view
    wanted: Callable[[], bool]                 # does a viewer subscribe?
    jpeg_of: Callable[[object], bytes] | None = None  # a message that is a JPEG already: its bytes, not re-encoded
    latest: object = None
    last_sent: float = -1e9
    received: int = 0
    sent: int = 0
    dropped: int = 0
    errors: int = 0
    last_error: str = ""
    lock: threading.Lock = field(default_factory=threading.Lock)


class FrameEncoder:
    """Rate-limited, drop-not-queue JPEG encoding of several image streams on one thread."""

    def __init__(self, rate_hz: float = 5.0, quality: int = 80) -> None:
        if not 0 < rate_hz <= 60:
            raise ValueError(f"image_rate_hz must be in (0, 60], got {rate_hz}")
        if not 1 <= quality <= 100:
            raise ValueError(f"jpeg_quality must be in [1, 100], got {quality}")
        self.period_s = 1.0 / rate_hz
        self.quality = quality
        self.streams: dict[str, _Stream] = {}
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="view-jpeg", daemon=True)

    def add(self, name: str, to_image, publish, wanted, jpeg_of=None) -> None:
        """``jpeg_of``: for a stream of JPEG messages (CompressedImage), their bytes, passed on as they are."""
        self.streams[name] = _Stream(to_image, publish, wanted, jpeg_of)

    def offer(self, name: str, msg) -> None:
        """From the ROS callback: keep only the newest message (the one it replaces is dropped)."""
        stream = self.streams[name]
        with stream.lock:
            if stream.latest is not None:
                stream.dropped += 1
            stream.latest = msg
            stream.received += 1
        self._wake.set()

    def start(self) -> FrameEncoder:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=5.0)

    def stats(self) -> dict[str, dict[str, int]]:
        return {name: {"received": s.received, "sent": s.sent, "dropped": s.dropped, "errors": s.errors}
                for name, s in self.streams.items()}

    def _run(self) -> None:
        while not self._stop.is_set():
            now = time.monotonic()
            next_due = now + self.period_s
            for stream in self.streams.values():
                due = stream.last_sent + self.period_s
                if due > now:
                    next_due = min(next_due, due)
                    continue
                with stream.lock:
                    msg, stream.latest = stream.latest, None
                if msg is None:
                    continue
                if not stream.wanted():
                    stream.dropped += 1
                    continue
                stream.last_sent = now
                try:
                    jpeg = stream.jpeg_of(msg) if stream.jpeg_of else encode_jpeg(stream.to_image(msg), self.quality)
                    stream.publish(jpeg, msg)
                    stream.sent += 1
                except Exception as exc:  # a bad frame must not end the view
                    stream.errors += 1
                    stream.last_error = f"{type(exc).__name__}: {exc}"
            self._wake.wait(max(0.0, next_due - time.monotonic()))
            self._wake.clear()
