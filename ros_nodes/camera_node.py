"""One camera: OpenCV capture (device index, device path or a video file for replays), newest frame only,
``/<camera>/image_raw`` at native size and ``/<camera>/image_small`` for the learner, with the same stamp, and
JPEG ``/<camera>/image_raw/compressed`` for viewing from another host (``ros_nodes.compressed_images``).
Run once per camera under its own name: ``--ros-args -r __node:=top_camera -p camera:=top -p device:=0``.

Capture controls (``fourcc``, ``buffer_size``, ``exposure_auto``/``exposure``, ``gain``,
``white_balance_auto``/``white_balance_k``, ``autofocus``/``focus``) apply to devices; a negative number
leaves that control to the camera. ``latency_s`` (measure it with ``sslrl doctor --latency``) is subtracted
from the stamps, so a stamp is the exposure time."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Any

import cv2
from rclpy.node import Node
from rclpy.time import Time

from ros_nodes import contract
from ros_nodes.compressed_images import JpegPublisher, jpeg_quality_setting, jpeg_rate_setting
from ros_nodes.frame_grabber import CameraControls, FrameGrabber
from ros_nodes.images import to_msg
from ros_nodes.node_main import run_node
from ros_nodes.params import declare_settings
from sslrl_core.settings import setting


def _tristate(value: int) -> bool | None:
    return None if value < 0 else bool(value)


def _optional(value: float) -> float | None:
    return None if value < 0 else float(value)


def _auto(what: str) -> Any:
    return setting(0, help=f"{what}: 1 auto, 0 manual, -1 the camera's", low=-1, high=1, flag=None)


def _manual(what: str, unit: str = "") -> Any:
    return setting(-1.0, help=f"{what}; < 0: leave it", unit=unit, flag=None)


@dataclass(frozen=True)
class CameraNodeConfig:
    """The camera node's parameters, with units and bounds (``declare_settings`` makes and checks them)."""

    camera: str = setting("top", help="camera name: the topic namespace", choices=contract.CAMERAS, flag=None)
    device: str = setting("0", help="device index, /dev/video* path, or a video file", flag=None)
    width: int = setting(640, help="frame width", unit="px", low=16, flag=None)
    height: int = setting(480, help="frame height", unit="px", low=16, flag=None)
    fps: float = setting(30.0, help="publication rate", unit="Hz", low=0, low_open=True, high=120, flag=None)
    small_size: int = setting(100, help="side of the learner's frames", unit="px", low=8, flag=None)
    loop_file: bool = setting(True, help="replay a video file from the start at its end", flag=None)
    latency_s: float = setting(0.0, help="exposure-to-read delay subtracted from the stamps", unit="s", low=0,
                               high=2, high_open=True, flag=None)
    fourcc: str | None = setting("MJPG", help="pixel format (MJPG, YUYV)", unset="the camera's", flag=None)
    buffer_size: int = setting(1, help="frames the driver queues", unit="frames", low=1, flag=None)
    exposure_auto: int = _auto("exposure")
    exposure: float = _manual("manual exposure (V4L2 units)")
    gain: float = _manual("gain")
    white_balance_auto: int = _auto("white balance")
    white_balance_k: float = _manual("manual white balance", unit="K")
    autofocus: int = _auto("focus")
    focus: float = _manual("manual focus")
    jpeg_quality: int = jpeg_quality_setting()
    jpeg_rate_hz: float = jpeg_rate_setting(10.0)


class CameraNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("camera", **kwargs)

        p, _ = declare_settings(self, CameraNodeConfig)  # a bad value: a one-line ValueError naming it
        self.camera, self.device = p["camera"], p["device"]
        self.width, self.height, self.fps, self.small_size = p["width"], p["height"], p["fps"], p["small_size"]
        self.loop_file, self.latency_s = p["loop_file"], p["latency_s"]
        controls = CameraControls(
            fourcc=p["fourcc"] or "", buffer_size=p["buffer_size"],
            exposure_auto=_tristate(p["exposure_auto"]), exposure=_optional(p["exposure"]),
            gain=_optional(p["gain"]),
            white_balance_auto=_tristate(p["white_balance_auto"]), white_balance_k=_optional(p["white_balance_k"]),
            autofocus=_tristate(p["autofocus"]), focus=_optional(p["focus"]),
        )
        raw, small = contract.image_raw(self.camera), contract.image_small(self.camera)
        self.raw_pub = self.create_publisher(raw.type, raw.name, raw.qos_pub)
        self.small_pub = self.create_publisher(small.type, small.name, small.qos_pub)
        self.jpeg = JpegPublisher(self, self.camera, p["jpeg_quality"], p["jpeg_rate_hz"])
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
        self.jpeg.offer(frame.image, stamp, frame_id)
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
