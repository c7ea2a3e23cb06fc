"""The reset's detection waits for the target node's verdict on fresh frames, not a fixed time: refused frames
("no target: ...") answer "not found" within a few frames, a detection answers at once, and frames that come late
(a loaded host) are waited for up to the timeout."""

from __future__ import annotations

import threading
import time

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped

from ros_nodes import contract
from ros_nodes.arm_client import RosArm
from tests.ros.helpers import Probe, wait_for


def _publish_frames(probe: Probe, found: bool, count: int, period_s: float, delay_s: float = 0.0) -> threading.Event:
    """Publish ``count`` target verdicts in a thread; set the returned event to stop it (before closing ``probe``:
    a publish on a destroyed node raises in the thread)."""
    stop = threading.Event()
    status_pub = probe.node.create_publisher(contract.TARGET_STATUS.type, contract.TARGET_STATUS.name,
                                             contract.TARGET_STATUS.qos_pub)
    target_pub = probe.node.create_publisher(contract.TARGET.type, contract.TARGET.name, contract.TARGET.qos_pub)

    def frames() -> None:
        if stop.wait(delay_s):
            return
        for _ in range(count):
            stamp = probe.node.get_clock().now().to_msg()
            status = DiagnosticStatus(name="target", hardware_id="top",
                                      message="found" if found else "no target: no red blob")
            status.level = DiagnosticStatus.OK if found else DiagnosticStatus.ERROR
            status.values = [KeyValue(key="found", value=str(found)), KeyValue(key="held", value="False"),
                             KeyValue(key="stamp", value=contract.stamp_to_str(stamp))]
            status_pub.publish(status)
            if found:
                target = PointStamped()
                target.header.stamp = stamp
                target.point.x, target.point.y, target.point.z = 0.23, 0.07, 0.0125
                target_pub.publish(target)
            if stop.wait(period_s):
                return

    wait_for(lambda: status_pub.get_subscription_count() > 0, 30, "the arm client's status subscription")
    thread = threading.Thread(target=frames, daemon=True)
    thread.start()
    stop.thread = thread  # type: ignore[attr-defined]
    return stop


def _stop_frames(stop: threading.Event | None) -> None:
    if stop is not None:
        stop.set()
        stop.thread.join(timeout=5)


def test_refused_frames_answer_not_found_without_waiting_out_the_timeout():
    client, frames = Probe("reset_client"), Probe("target_stand_in")
    publishing = None
    try:
        arm = RosArm(client.node)
        publishing = _publish_frames(frames, found=False, count=20, period_s=0.1)
        started = time.monotonic()
        assert arm.fresh_target_mm(30.0) is None
        assert time.monotonic() - started < 10.0  # three refused frames, not the 30 s timeout
    finally:
        _stop_frames(publishing)
        client.close()
        frames.close()


def test_a_detection_that_comes_late_is_waited_for():
    client, frames = Probe("reset_client_late"), Probe("target_stand_in_late")
    publishing = None
    try:
        arm = RosArm(client.node)
        publishing = _publish_frames(frames, found=True, count=5, period_s=0.1, delay_s=4.0)  # a host 4 s behind
        cube = arm.fresh_target_mm(30.0)
        assert cube is not None and abs(cube[0] - 230.0) < 1e-6 and abs(cube[1] - 70.0) < 1e-6
    finally:
        _stop_frames(publishing)
        client.close()
        frames.close()
