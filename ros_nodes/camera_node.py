"""One camera: OpenCV capture (device index, device path or a video file for replays), newest frame only,
``/<camera>/image_raw`` at native size and ``/<camera>/image_small`` for the learner, with the same stamp.
Run once per camera under its own name: ``--ros-args -r __node:=top_camera -p camera:=top -p device:=0``.

Capture controls (``fourcc``, ``buffer_size``, ``exposure_auto``/``exposure``, ``gain``,
``white_balance_auto``/``white_balance_k``, ``autofocus``/``focus``) apply to devices; a negative number
leaves that control to the camera. ``latency_s`` (measure it with ``sslrl doctor --latency``) is subtracted
from the stamps, so a stamp is the exposure time."""

from __future__ import annotations

import sys

import cv2
from rclpy.node import Node
from rclpy.time import Time

from ros_nodes import contract, params
from ros_nodes.frame_grabber import CameraControls, FrameGrabber
from ros_nodes.images import to_msg
from ros_nodes.node_main import run_node


def _tristate(value: int) -> bool | None:
    if value not in (-1, 0, 1):
        raise ValueError(f"camera: auto controls take 1 (auto), 0 (manual) or -1 (the camera's), got {value}")
    return None if value < 0 else bool(value)


def _optional(value: float) -> float | None:
    return None if value < 0 else float(value)


class CameraNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("camera", **kwargs)

        def declare(name, default, description):
            return params.declare(self, name, default, description)  # ints accepted for floats

        self.camera = declare("camera", "top", "camera name: the topic namespace")
        self.device = str(declare("device", "0", "device index, /dev/video* path, or a video file"))
        self.width = declare("width", 640, "frame width")
        self.height = declare("height", 480, "frame height")
        self.fps = declare("fps", 30.0, "publication rate")
        self.small_size = declare("small_size", 100, "side of the learner's frames")
        self.loop_file = declare("loop_file", True, "replay a video file from the start at its end")
        self.latency_s = float(declare("latency_s", 0.0, "exposure-to-read delay subtracted from the stamps, s"))
        controls = CameraControls(
            fourcc=declare("fourcc", "MJPG", "pixel format (MJPG, YUYV; empty: the camera's)"),
            buffer_size=declare("buffer_size", 1, "frames the driver queues"),
            exposure_auto=_tristate(declare("exposure_auto", 0, "1 auto, 0 manual, -1 the camera's")),
            exposure=_optional(declare("exposure", -1.0, "manual exposure (V4L2 units); < 0: leave it")),
            gain=_optional(declare("gain", -1.0, "gain; < 0: leave it")),
            white_balance_auto=_tristate(declare("white_balance_auto", 0, "1 auto, 0 manual, -1 the camera's")),
            white_balance_k=_optional(declare("white_balance_k", -1.0, "manual white balance, K; < 0: leave it")),
            autofocus=_tristate(declare("autofocus", 0, "1 auto, 0 manual, -1 the camera's")),
            focus=_optional(declare("focus", -1.0, "manual focus; < 0: leave it")),
        )
        if self.camera not in contract.CAMERAS:
            raise ValueError(f"camera: camera must be one of {contract.CAMERAS}, got {self.camera!r}")
        if self.width < 16 or self.height < 16 or not 0 < self.fps <= 120 or self.small_size < 8:
            raise ValueError("camera: width/height >= 16, 0 < fps <= 120 and small_size >= 8 required")
        raw, small = contract.image_raw(self.camera), contract.image_small(self.camera)
        self.raw_pub = self.create_publisher(raw.type, raw.name, raw.qos_pub)
        self.small_pub = self.create_publisher(small.type, small.name, small.qos_pub)
        self.published = 0
        # Every new frame is published from the grabber thread as soon as it is read: no timer to beat against
        # the camera's own rate, and only the newest frame ever waits.
        self.grabber = FrameGrabber(self.device, self.width, self.height, self.fps, self.loop_file,
                                    log=lambda m: self.get_logger().warning(m), on_frame=self._publish,
                                    controls=controls, latency_s=self.latency_s).start()

    def _publish(self, frame) -> None:
        stamp = Time(nanoseconds=int(frame.wall_time * 1e9)).to_msg()  # capture time, not publication time
        frame_id = f"{self.camera}_camera"
        self.raw_pub.publish(to_msg(frame.image, stamp, frame_id))
        small = cv2.resize(frame.image, (self.small_size, self.small_size), interpolation=cv2.INTER_AREA)
        self.small_pub.publish(to_msg(small, stamp, frame_id))
        self.published += 1

    def shutdown(self) -> None:
        self.grabber.stop()
        print(f"camera {self.camera}: published {self.published} frames, {self.grabber.reconnects} reconnects",
              flush=True)


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(CameraNode, args))


if __name__ == "__main__":
    main()
