"""The camera node on a video file (replays), and on a camera that vanishes and comes back."""

from __future__ import annotations

import shutil

import cv2
import numpy as np

from ros_nodes import contract
from ros_nodes.frame_grabber import FrameGrabber
from ros_nodes.images import from_msg
from tests.ros.helpers import Probe, assert_jpeg_of_raw, start, stop, wait_for


def _video(path, frames: int = 12, size=(64, 48)) -> None:
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 20.0, size)
    assert writer.isOpened()
    for i in range(frames):
        image = np.zeros((size[1], size[0], 3), np.uint8)
        image[:, :, 2] = 40 + 15 * i  # red ramps up frame by frame (BGR order in OpenCV)
        writer.write(image)
    writer.release()


def test_camera_node_publishes_raw_and_small_frames_from_a_video_file(tmp_path):
    video = tmp_path / "top.avi"
    _video(video)
    node = start("-m", "ros_nodes.camera_node", "--ros-args", "-r", "__node:=top_camera", "-p", "camera:=front",
                 "-p", f"device:={video}", "-p", "width:=64", "-p", "height:=48", "-p", "fps:=20.0",
                 "-p", "small_size:=16")
    probe = Probe()
    try:
        raw, small, jpeg = [], [], []
        raw_topic, small_topic = contract.image_raw("front"), contract.image_small("front")
        jpeg_topic = contract.image_compressed("front")
        probe.node.create_subscription(raw_topic.type, raw_topic.name, raw.append, raw_topic.qos_sub)
        probe.node.create_subscription(small_topic.type, small_topic.name, small.append, small_topic.qos_sub)
        probe.node.create_subscription(jpeg_topic.type, jpeg_topic.name, jpeg.append, jpeg_topic.qos_sub)
        wait_for(lambda: len(raw) >= 15 and len(small) >= 15 and len(jpeg) >= 2, 30,
                 "frames past the end of the file (it loops)")
        frame = from_msg(raw[-1])
        assert frame.shape == (48, 64, 3) and raw[-1].encoding == "rgb8"
        assert from_msg(small[-1]).shape == (16, 16, 3)
        assert frame[..., 0].mean() > 30 and frame[..., 2].mean() < 10  # BGR converted to RGB
        stamps = [contract.stamp_to_ns(m.header.stamp) for m in raw]
        assert all(b > a for a, b in zip(stamps, stamps[1:], strict=False))
        assert {contract.stamp_to_ns(m.header.stamp) for m in small} <= set(stamps)  # same stamps as raw
        assert_jpeg_of_raw(jpeg, raw, max_per_s=10.0)  # the default jpeg_rate_hz: 10 of the camera's 20 Hz
    finally:
        probe.close()
        stop(node)


def test_grabber_reconnects_when_the_camera_vanishes_and_returns(tmp_path):
    video = tmp_path / "cam.avi"
    _video(video, frames=4)
    spare = tmp_path / "spare.avi"
    shutil.copy(video, spare)
    messages = []
    grabber = FrameGrabber(str(video), 64, 48, fps=40.0, backoff_s=(0.05, 0.2), log=messages.append).start()
    try:
        wait_for(lambda: grabber.latest() is not None, 10, "the first frame")
        video.unlink()  # the camera disappears
        wait_for(lambda: not grabber.connected.is_set(), 10, "the grabber to notice")
        wait_for(lambda: any("retrying" in m for m in messages), 10, "a reconnect attempt")
        count = grabber.latest().index
        shutil.copy(spare, video)  # ... and comes back
        wait_for(lambda: grabber.latest().index > count + 3, 10, "frames after the camera returned")
        assert grabber.reconnects >= 1
    finally:
        grabber.stop()


def test_camera_node_refuses_an_unknown_camera_name(tmp_path):
    proc = start("-m", "ros_nodes.camera_node", "--ros-args", "-p", "camera:=side")
    out = proc.communicate(timeout=60)[0]
    assert proc.returncode == 2 and "camera must be one of" in out


class _FakeCapture:
    """A capture that takes some settings and ignores others, like real V4L2 drivers do."""

    def __init__(self, refuses: set[int]) -> None:
        self.values: dict[int, float] = {}
        self.refuses = refuses
        self.order: list[int] = []

    def set(self, prop: int, value: float) -> bool:
        self.order.append(prop)
        if prop in self.refuses:
            return False
        self.values[prop] = value
        return True

    def get(self, prop: int) -> float:
        return self.values.get(prop, 0.0)


def test_camera_controls_are_set_in_order_read_back_and_reported():
    from ros_nodes.frame_grabber import CameraControls, apply_controls

    controls = CameraControls(fourcc="MJPG", exposure_auto=False, exposure=150.0, white_balance_k=4000.0,
                              autofocus=False, focus=0.0)
    capture = _FakeCapture(refuses={cv2.CAP_PROP_FOCUS})
    problems = apply_controls(capture, controls, 640, 480, 30.0)
    assert capture.order[0] == cv2.CAP_PROP_FOURCC and capture.order[1] == cv2.CAP_PROP_FRAME_WIDTH
    assert capture.order.index(cv2.CAP_PROP_AUTO_EXPOSURE) < capture.order.index(cv2.CAP_PROP_EXPOSURE)
    assert capture.values[cv2.CAP_PROP_BUFFERSIZE] == 1.0
    assert capture.values[cv2.CAP_PROP_FOURCC] == cv2.VideoWriter_fourcc(*"MJPG")
    assert problems == ["focus: asked 0, camera has 0 (set refused)"]
    assert CameraControls(exposure_auto=True, exposure=10.0).settings()[2][0] == "exposure_auto"
    assert "exposure" not in [n for n, _, _ in CameraControls(exposure_auto=True, exposure=10.0).settings()]


def test_latency_is_subtracted_from_the_frame_time(tmp_path):
    import time

    video = tmp_path / "cam.avi"
    _video(video, frames=4)
    grabber = FrameGrabber(str(video), 64, 48, fps=40.0, latency_s=0.5).start()
    try:
        wait_for(lambda: grabber.latest() is not None, 10, "the first frame")
        assert time.time() - grabber.latest().wall_time >= 0.5
    finally:
        grabber.stop()
