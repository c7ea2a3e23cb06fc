"""OpenCV capture in a thread that keeps only the newest frame (OpenCV's own buffer returns stale frames),
reconnecting with backoff when the camera disappears. Plain Python: the camera node publishes what it grabs."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np


@dataclass
class Frame:
    image: np.ndarray  # HxWx3 uint8 RGB
    wall_time: float  # time.time() when it was read
    index: int


class FrameGrabber:
    def __init__(self, device: str, width: int = 640, height: int = 480, fps: float = 30.0,
                 loop_file: bool = True, backoff_s: tuple[float, float] = (0.2, 5.0), log=print,
                 on_frame=None) -> None:
        self.device = device
        self.width, self.height, self.fps = width, height, fps
        self.loop_file = loop_file
        self.backoff_s = backoff_s
        self.log = log
        self.on_frame = on_frame  # called from the grabber thread with every new Frame
        self.is_file = not device.isdigit() and not device.startswith("/dev/")
        self._lock = threading.Lock()
        self._latest: Frame | None = None
        self._count = 0
        self._stop = threading.Event()
        self.connected = threading.Event()
        self.reconnects = 0
        self.last_error = ""
        self._thread = threading.Thread(target=self._run, name=f"grabber-{device}", daemon=True)

    def start(self) -> FrameGrabber:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)

    def latest(self) -> Frame | None:
        with self._lock:
            return self._latest

    def _open(self) -> cv2.VideoCapture | None:
        if self.is_file and not Path(self.device).exists():
            self.last_error = f"video file {self.device} does not exist"
            return None
        source = int(self.device) if self.device.isdigit() else self.device
        cap = cv2.VideoCapture(source)
        if not cap.isOpened():
            self.last_error = f"cannot open camera {self.device!r} (unplugged, busy, or no permission?)"
            cap.release()
            return None
        if not self.is_file:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
            cap.set(cv2.CAP_PROP_FPS, self.fps)
        return cap

    def _run(self) -> None:
        delay = self.backoff_s[0]
        period = 1.0 / self.fps if self.is_file else 0.0  # a file plays at the camera's rate
        lost = False  # the last session ended in a failure (not the end of a looping file)
        while not self._stop.is_set():
            cap = self._open()
            if cap is None:
                lost = lost or self._count > 0
                self.connected.clear()
                self.log(f"camera {self.device}: {self.last_error}; retrying in {delay:.1f} s")
                self._stop.wait(delay)
                delay = min(delay * 2, self.backoff_s[1])
                continue
            if lost:
                self.reconnects += 1
                self.log(f"camera {self.device}: reconnected")
                lost = False
            self.connected.set()
            delay = self.backoff_s[0]
            next_time = time.monotonic()
            while not self._stop.is_set():
                ok, bgr = cap.read()
                if (not ok or bgr is None) and self.is_file and self.loop_file and Path(self.device).exists():
                    # End of the file: rewind (much faster than reopening), reopen if that fails.
                    if cap.set(cv2.CAP_PROP_POS_FRAMES, 0):
                        ok, bgr = cap.read()
                    if not ok or bgr is None:
                        break
                if not ok or bgr is None:
                    self.last_error = f"camera {self.device} stopped delivering frames"
                    self.log(f"{self.last_error}; reconnecting")
                    lost = True
                    break
                frame = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
                if frame.shape[:2] != (self.height, self.width):
                    frame = cv2.resize(frame, (self.width, self.height), interpolation=cv2.INTER_AREA)
                with self._lock:
                    self._count += 1
                    self._latest = Frame(frame, time.time(), self._count)
                    latest = self._latest
                if self.on_frame is not None:
                    self.on_frame(latest)
                if period:
                    next_time += period
                    self._stop.wait(max(0.0, next_time - time.monotonic()))
            cap.release()
            self.connected.clear()
