"""OpenCV capture in a thread that keeps only the newest frame (OpenCV's own buffer returns stale frames),
reconnecting with backoff when the camera disappears. Plain Python: the camera node publishes what it grabs.

``CameraControls`` are applied to a device (not to a video file) after every (re)connection, through V4L2
explicitly (OpenCV's control mapping is backend-specific): every ``set()`` is checked and read back, and what
the camera did not take is reported once per connection. ``latency_s`` is subtracted from the read time, so a
frame's time is when it was exposed, not when the host got it."""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import cv2.utils.logging
import numpy as np


@dataclass
class Frame:
    image: np.ndarray  # HxWx3 uint8 RGB
    wall_time: float  # time.time() when it was read, minus the camera's latency: when it was exposed
    index: int


# V4L2's auto-exposure menu through OpenCV's V4L2 backend: 3 = aperture priority (auto), 1 = manual.
V4L2_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL = 3.0, 1.0


@dataclass(frozen=True)
class CameraControls:
    """Capture settings for a real camera; None leaves the camera's own setting alone."""

    fourcc: str = "MJPG"  # compressed: two 640x480 cameras at 30 fps fit one USB 2.0 bus
    buffer_size: int = 1  # one queued frame: the newest, not one from a second ago
    exposure_auto: bool | None = False  # fixed exposure for training: auto changes brightness and frame rate
    exposure: float | None = None  # V4L2 units (often 100 us steps); used when exposure_auto is False
    gain: float | None = None
    white_balance_auto: bool | None = False
    white_balance_k: float | None = None  # colour temperature when white_balance_auto is False
    autofocus: bool | None = False  # autofocus hunts when the arm moves through the view
    focus: float | None = None

    def __post_init__(self) -> None:
        if self.fourcc and len(self.fourcc) != 4:
            raise ValueError(f"fourcc must be four characters such as MJPG or YUYV, got {self.fourcc!r}")
        if self.buffer_size < 1:
            raise ValueError(f"buffer_size must be >= 1, got {self.buffer_size}")

    def settings(self) -> list[tuple[str, int, float]]:
        """(name, OpenCV property, value) in the order they must be set (auto modes before their values)."""
        out: list[tuple[str, int, float]] = []
        if self.fourcc:
            out.append(("fourcc", cv2.CAP_PROP_FOURCC, float(cv2.VideoWriter_fourcc(*self.fourcc))))
        out.append(("buffer_size", cv2.CAP_PROP_BUFFERSIZE, float(self.buffer_size)))
        if self.exposure_auto is not None:
            mode = V4L2_EXPOSURE_AUTO if self.exposure_auto else V4L2_EXPOSURE_MANUAL
            out.append(("exposure_auto", cv2.CAP_PROP_AUTO_EXPOSURE, mode))
        if self.exposure is not None and not self.exposure_auto:
            out.append(("exposure", cv2.CAP_PROP_EXPOSURE, float(self.exposure)))
        if self.gain is not None:
            out.append(("gain", cv2.CAP_PROP_GAIN, float(self.gain)))
        if self.white_balance_auto is not None:
            out.append(("white_balance_auto", cv2.CAP_PROP_AUTO_WB, float(self.white_balance_auto)))
        if self.white_balance_k is not None and not self.white_balance_auto:
            out.append(("white_balance_k", cv2.CAP_PROP_WB_TEMPERATURE, float(self.white_balance_k)))
        if self.autofocus is not None:
            out.append(("autofocus", cv2.CAP_PROP_AUTOFOCUS, float(self.autofocus)))
        if self.focus is not None and not self.autofocus:
            out.append(("focus", cv2.CAP_PROP_FOCUS, float(self.focus)))
        return out


def apply_controls(cap, controls: CameraControls, width: int, height: int, fps: float) -> list[str]:
    """Set format and controls on an open capture; returns one line per setting the camera did not take."""
    problems = []
    size = [("width", cv2.CAP_PROP_FRAME_WIDTH, float(width)), ("height", cv2.CAP_PROP_FRAME_HEIGHT, float(height)),
            ("fps", cv2.CAP_PROP_FPS, float(fps))]
    settings = controls.settings()
    # The format first (a new FOURCC may reset the size), then size and rate, then the controls.
    wanted = settings[:1] + size + settings[1:] if controls.fourcc else size + settings
    for name, prop, value in wanted:
        accepted = cap.set(prop, value)
        actual = cap.get(prop)
        if not accepted or abs(actual - value) > max(1e-3, 1e-3 * abs(value)):
            shown = _fourcc_text(actual) if name == "fourcc" else f"{actual:g}"
            asked = controls.fourcc if name == "fourcc" else f"{value:g}"
            problems.append(f"{name}: asked {asked}, camera has {shown}" + ("" if accepted else " (set refused)"))
    return problems


def _fourcc_text(value: float) -> str:
    code = int(value)
    return "".join(chr((code >> (8 * i)) & 0xFF) for i in range(4)) if code > 0 else "?"


class FrameGrabber:
    def __init__(self, device: str, width: int = 640, height: int = 480, fps: float = 30.0,
                 loop_file: bool = True, backoff_s: tuple[float, float] = (0.2, 5.0), log=print,
                 on_frame=None, controls: CameraControls | None = None, latency_s: float = 0.0) -> None:
        if not 0.0 <= latency_s < 2.0:
            raise ValueError(f"latency_s must be in [0, 2) s, got {latency_s}")
        self.device = device
        self.controls = controls or CameraControls()
        self.latency_s = latency_s
        self.control_problems: list[str] = []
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
        # OpenCV's own warnings for a missing camera (two per try) would bury the one line below that names it
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
        cap = cv2.VideoCapture(source) if self.is_file else cv2.VideoCapture(source, cv2.CAP_V4L2)
        if not cap.isOpened():
            self.last_error = f"cannot open camera {self.device!r} (unplugged, busy, or no permission?)"
            cap.release()
            return None
        if not self.is_file:
            self.control_problems = apply_controls(cap, self.controls, self.width, self.height, self.fps)
            for problem in self.control_problems:
                self.log(f"camera {self.device}: {problem} (`v4l2-ctl -d {self.device} -l` lists its controls)")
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
                    self._latest = Frame(frame, time.time() - self.latency_s, self._count)
                    latest = self._latest
                if self.on_frame is not None:
                    self.on_frame(latest)
                if period:
                    next_time += period
                    self._stop.wait(max(0.0, next_time - time.monotonic()))
            cap.release()
            self.connected.clear()
