"""``sslrl doctor --latency``: record the arm moving the tag while the cameras watch, then each camera's latency.

The arm strokes the tool tag back and forth along x, y, z and two diagonals around ``centre_mm`` (where both
cameras see the tag). Its reported poses are recorded with the time they were read, every camera frame with
the time it was read, and :func:`calibration.latency.estimate_latency` finds the lag that best aligns the tag's
image track with the pose stream.

- ``--twin``: the realistic twin, directly in simulated time (no ROS, like ``sslrl calibrate --twin``): a pose
  every control tick (10 ms), frames at ``fps`` stamped at the simulated time they are delivered.
- robot: the arm over its serial port (its ``@3`` position reports, asked for every 20 ms, stamped when they
  arrive; the report's own transmission time is accounted for) and the cameras through OpenCV, each read in
  its own thread as fast as it delivers, stamped when read, like the camera node stamps.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from calibration.images import to_gray
from calibration.latency import LatencyError, LatencyEstimate, estimate_latency
from calibration.tags import TagDetector

CENTRE_MM = (265.0, -90.0, 45.0)  # in front of and right of the base: the front camera sees the tag there
AMPLITUDE_MM = 25.0
SPEED_MM_PER_S = 120.0
PAUSE_S = 0.25
REPORT_INTERVAL_S = 0.02
SERIAL_BAUD = 115200


def stroke_targets(centre_mm=CENTRE_MM, amplitude_mm: float = AMPLITUDE_MM, strokes: int = 10) -> np.ndarray:
    """(strokes + 1, 3) targets: from one end of a stroke to the other, along x, y, z and diagonals in turn."""
    axes = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, -1, 1]], float)
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    centre = np.asarray(centre_mm, float)
    targets = []
    for i in range(strokes):
        axis = axes[(i // 2) % len(axes)]
        sign = 1.0 if i % 2 == 0 else -1.0
        if i % 2 == 0:
            targets.append(centre - sign * amplitude_mm * axis)
        targets.append(centre + sign * amplitude_mm * axis)
    return np.array(targets)


@dataclass
class LatencyRecording:
    """Reported poses and, per camera, frame read times and the tag's pixel position (NaN: not found)."""

    pose_t: list[float] = field(default_factory=list)
    pose_xyz: list[np.ndarray] = field(default_factory=list)
    frame_t: dict[str, list[float]] = field(default_factory=dict)
    frame_uv: dict[str, list[np.ndarray]] = field(default_factory=dict)
    pose_delay_s: float = 0.0

    def add_frame(self, camera: str, t: float, uv) -> None:
        self.frame_t.setdefault(camera, []).append(float(t))
        self.frame_uv.setdefault(camera, []).append(np.full(2, np.nan) if uv is None else np.asarray(uv, float))

    def estimate(self, camera: str, max_latency_s: float = 0.4) -> LatencyEstimate:
        if not self.frame_t.get(camera):
            raise LatencyError(f"camera {camera} delivered no frame")
        return estimate_latency(np.array(self.pose_t), np.array(self.pose_xyz), np.array(self.frame_t[camera]),
                                np.array(self.frame_uv[camera]), max_latency_s=max_latency_s,
                                pose_delay_s=self.pose_delay_s)


def _tag_centre(detector: TagDetector, image: np.ndarray, tag_id: int):
    detection = detector.detect_id(image, tag_id)
    return None if detection is None else detection.center_px


def record_twin(twin, cameras, tag_id: int, targets: np.ndarray, fps: float = 30.0, size=(640, 480),
                speed_mm_per_s: float = SPEED_MM_PER_S, pause_s: float = PAUSE_S,
                detector: TagDetector | None = None, progress: Callable[[str], None] | None = None) -> LatencyRecording:
    """Stroke the twin's arm through ``targets`` in simulated time, with every camera delivering frames;
    ``progress`` gets a line per stroke."""
    detector = detector or TagDetector(upsample=2)
    recording = LatencyRecording()
    tick = twin.config.control_period_steps * twin.model.opt.timestep
    twin.move_to(targets[0], speed_mm_per_s)
    twin.run_for(0.5)  # rest, and let the frame history fill past the longest latency
    # Each camera on its own frame clock, not in phase with the other or with the control ticks.
    next_frame = {c: twin.time_s + (i + 0.37) / (len(cameras) * fps) for i, c in enumerate(cameras)}

    def run(seconds: float) -> None:
        end = twin.time_s + seconds
        while twin.time_s < end - 1e-9:
            twin.step(twin.config.control_period_steps)
            recording.pose_t.append(twin.time_s)
            recording.pose_xyz.append(twin.position_mm())
            for camera in cameras:
                if twin.time_s >= next_frame[camera]:
                    next_frame[camera] += 1.0 / fps
                    image = twin.render(camera, *size)
                    recording.add_frame(camera, twin.time_s, _tag_centre(detector, image, tag_id))

    run(pause_s)
    for i, target in enumerate(targets[1:], 1):
        _say(progress, f"latency: stroke {i}/{len(targets) - 1} (twin, simulated time)")
        duration = twin.begin_move(target, speed_mm_per_s)
        run(duration + tick)
        run(pause_s)
    return recording


def _say(progress: Callable[[str], None] | None, line: str) -> None:
    if progress is not None:
        progress(line)


def print_progress(line: str) -> None:
    """Progress lines on stderr, so that a long measurement is not silent."""
    print(line, file=sys.stderr, flush=True)


def record_robot(port: str, grabs: dict, tag_id: int, targets: np.ndarray,
                 speed_mm_per_s: float = SPEED_MM_PER_S, pause_s: float = PAUSE_S,
                 detector: TagDetector | None = None,
                 progress: Callable[[str], None] | None = None) -> LatencyRecording:
    """Stroke the real arm over its serial port while each camera is read in its own thread (``progress``: a line
    per stroke and for the detection afterwards).

    ``grabs``: camera name -> function returning the camera's next frame (blocking until it comes; None when
    the camera stops), stamped here when it returns, as the camera node stamps its reads. A grab's ``close()``,
    where it has one, is called from the thread that read it (OpenGL and some drivers want that)."""
    from uarm import wire
    from uarm.serial_client import SerialArmBackend

    recording = LatencyRecording()
    lock = threading.Lock()
    frames: dict[str, list[tuple[float, np.ndarray]]] = {name: [] for name in grabs}
    stop = threading.Event()
    line_bits = 10  # start + 8 data + stop bits per byte
    decimals: list[int] = []  # the dialect's, once connected

    def on_event(text: str) -> None:
        now = time.monotonic()
        event = wire.find_event(text)
        if event is None or event.code != 3 or not decimals:
            return
        try:
            xyz = wire.parse_report(event.tokens, decimals[0])
        except wire.WireError:  # a garbled report is not a pose
            return
        with lock:
            recording.pose_t.append(now)
            recording.pose_xyz.append(np.asarray(xyz, float))
            recording.pose_delay_s = (len(text) + 2) * line_bits / SERIAL_BAUD  # the report's own transfer

    def close(name: str) -> None:
        closer = getattr(grabs[name], "close", None)
        if closer is not None:
            closer()

    def read_camera(name: str) -> None:
        try:
            while not stop.is_set():
                frame = grabs[name]()
                now = time.monotonic()
                if frame is None:
                    break
                frames[name].append((now, to_gray(frame, f"camera {name} frame")))
        finally:
            close(name)

    backend = SerialArmBackend(port, reconnect_attempts=1, report_interval_s=REPORT_INTERVAL_S, on_event=on_event)
    threads = {name: threading.Thread(target=read_camera, args=(name,), daemon=True) for name in grabs}
    try:
        backend.connect()
        decimals.append(wire.DECIMALS[backend.health()["dialect"]])
        backend.move_to(targets[0], speed_mm_per_s)
        with lock:  # the strokes start here
            recording.pose_t.clear()
            recording.pose_xyz.clear()
        for thread in threads.values():
            thread.start()
        time.sleep(0.5 + pause_s)
        for i, target in enumerate(targets[1:], 1):
            _say(progress, f"latency: stroke {i}/{len(targets) - 1} (the arm moves the tag)")
            backend.move_to(target, speed_mm_per_s)
            time.sleep(pause_s)
    finally:
        stop.set()
        for name, thread in threads.items():
            if thread.ident is None:
                close(name)  # never started: the arm failed first
            else:
                thread.join(timeout=5.0)
        backend.close()
    detector = detector or TagDetector(upsample=2)
    _say(progress, f"latency: finding the tag in {sum(len(t) for t in frames.values())} frames")
    for name, taken in frames.items():
        for t, gray in taken:
            recording.add_frame(name, t, _tag_centre(detector, gray, tag_id))
    return recording


class OpenCVCamera:
    """The next frame of an OpenCV camera (index, /dev path or video file), one frame buffered; None at its end.
    Grey is all the tag detector needs, so frames stay BGR."""

    def __init__(self, spec: str, size=(640, 480)) -> None:
        import cv2

        self.cap = cv2.VideoCapture(int(spec) if spec.isdigit() else spec)
        if not self.cap.isOpened():
            raise RuntimeError(f"camera {spec} could not be opened")
        self.cap.set(cv2.CAP_PROP_FRAME_WIDTH, size[0])
        self.cap.set(cv2.CAP_PROP_FRAME_HEIGHT, size[1])
        self.cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)

    def __call__(self):
        ok, bgr = self.cap.read()
        return bgr if ok else None

    def close(self) -> None:
        self.cap.release()


def latency_checks(recording: LatencyRecording, cameras, truth_s: dict[str, float] | None = None,
                   max_latency_s: float = 0.4, max_uncertainty_s: float = 0.01):
    """(one doctor line per camera: the latency with its uncertainty, {camera: estimate} of those measured)."""
    from sslrl.bringup.doctor import CheckResult

    results, estimates = [], {}
    for camera in cameras:
        name = f"camera latency {camera}"
        try:
            estimate = recording.estimate(camera, max_latency_s)
        except LatencyError as exc:
            results.append(CheckResult(name, False, str(exc), "make sure both cameras see the tool tag around "
                                       f"{CENTRE_MM} mm (or pass --latency-at X,Y,Z where they do) and are lit",
                                       required=False))
            continue
        estimates[camera] = estimate
        detail = estimate.summary()
        if truth_s is not None and camera in truth_s:
            detail += f"; the twin's true latency {truth_s[camera] * 1000.0:.1f} ms"
        ok = estimate.uncertainty_s <= max_uncertainty_s
        results.append(CheckResult(name, ok, detail, "the estimate is uncertain: more light (less blur), the tag "
                                   "in full view through every stroke, and run it again", required=False))
    return results, estimates


def twin_latency_checks(seed: int = 0, centre_mm=CENTRE_MM, strokes: int = 10, fps: float = 30.0,
                        size=(640, 480)):
    """Measure both cameras of the realistic twin (seed ``seed``); the lines name the true latency too."""
    from sim_twin import TAG_ID, TwinConfig, UArmTwin
    from sim_twin.realism import RealismConfig

    with UArmTwin(TwinConfig(fast_render=True, realism=RealismConfig()), seed=seed) as twin:
        recording = record_twin(twin, twin.camera_names, TAG_ID, stroke_targets(centre_mm, strokes=strokes),
                                fps=fps, size=size, progress=print_progress)
        truth = {c: twin.camera_latency_s(c) for c in twin.camera_names}
        return latency_checks(recording, twin.camera_names, truth)


def robot_latency_checks(port: str, camera_specs: list[str], tag_id: int, centre_mm=CENTRE_MM, strokes: int = 10):
    from ros_nodes.contract import CAMERAS
    from sslrl.bringup.doctor import CheckResult

    names = tuple(CAMERAS[: len(camera_specs)])
    grabs: dict[str, OpenCVCamera] = {}
    try:
        for name, spec in zip(names, camera_specs, strict=True):
            grabs[name] = OpenCVCamera(spec)
        recording = record_robot(port, grabs, tag_id, stroke_targets(centre_mm, strokes=strokes),
                                 progress=print_progress)
    except Exception as exc:  # noqa: BLE001 - any failure to move the arm or read a camera is this check's finding
        if len(grabs) < len(names):  # record_robot closes those it was given
            for camera in grabs.values():
                camera.close()
        return [CheckResult("camera latency", False, f"could not record the arm and cameras: {exc}",
                            "run `sslrl doctor` without --latency first and fix what it reports")], {}
    return latency_checks(recording, names)


def paste_lines(estimates: dict[str, LatencyEstimate], twin: bool = False) -> list[str]:
    """The camera-node parameter lines to paste, one per measured camera."""
    if not estimates:
        return []
    lines = ["# the twin node stamps its frames with its true latency; cameras like these would take:" if twin
             else "# camera latency: add to each camera node's parameters in config/ros/robot.yaml"]
    for camera, estimate in estimates.items():
        lines.append(f"  {camera}_camera: {{..., {estimate.yaml_line()}}}")
    return lines
