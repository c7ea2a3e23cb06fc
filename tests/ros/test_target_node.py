"""The target node with colour thresholds as parameters, a lens in its calibration, and its mask image."""

from __future__ import annotations

import threading
from types import SimpleNamespace

import cv2
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

from calibration.camera_model import LensDistortion, ProjectiveCameraModel
from ros_nodes import contract
from ros_nodes.calibration_msgs import to_camera_info
from ros_nodes.images import from_msg, to_msg
from tests.calibration.conftest import background, draw_cube, top_camera
from tests.ros.helpers import Probe, start, stop, wait_for

CUBE_MM = np.array([300.0, -180.0, 12.5])  # far from the optical axis, where the lens bends most


def test_blue_cube_through_a_distorting_lens_is_found_with_parameter_thresholds():
    camera = top_camera()
    lens = LensDistortion(camera.camera_matrix, np.array([-0.3, 0.05, 0.0, 0.0, 0.0]))
    model = ProjectiveCameraModel(camera.projection, lens)
    ideal = draw_cube(background(), camera, CUBE_MM, 25.0, rgb=(30, 60, 210))
    ideal[40:140, 30:200] = (150, 150, 145)  # no blue patch of the synthetic table under a blue threshold
    raw = cv2.remap(ideal, *lens.raw_to_ideal_maps(640, 480), cv2.INTER_LINEAR)
    node = start("-m", "ros_nodes.target_node", "--ros-args", "-p", "hsv_hue:=[105, 125]",
                 "-p", "hsv_saturation:=[120, 255]", "-p", "min_area_px:=30")
    probe = Probe()
    try:
        cal_topic, raw_topic = contract.calibration("top"), contract.image_raw("top")
        cal_pub = probe.node.create_publisher(cal_topic.type, cal_topic.name, cal_topic.qos_pub)
        img_pub = probe.node.create_publisher(raw_topic.type, raw_topic.name, raw_topic.qos_pub)
        targets, masks = [], []
        probe.node.create_subscription(contract.TARGET.type, contract.TARGET.name, targets.append,
                                       contract.TARGET.qos_sub)
        probe.node.create_subscription(contract.TARGET_MASK.type, contract.TARGET_MASK.name, masks.append,
                                       contract.TARGET_MASK.qos_sub)
        cal_pub.publish(to_camera_info(SimpleNamespace(image_size=(640, 480), model=model),
                                       probe.node.get_clock().now().to_msg()))

        def publish_and_check():
            img_pub.publish(to_msg(raw, probe.node.get_clock().now().to_msg(), "top_camera"))
            return targets and masks

        wait_for(publish_and_check, 60, "a target and a mask image", poll=0.3)
        point = np.array([targets[-1].point.x, targets[-1].point.y, targets[-1].point.z]) * 1000.0
        assert np.linalg.norm(point - CUBE_MM) < 1.5, point
        # Without undistorting the centroid the same detection would be millimetres off.
        from calibration.target import TargetDetector, TargetDetectorConfig, TargetLocator

        config = TargetDetectorConfig.from_dict({"hsv": {"hue": [105, 125]}, "min_area_px": 30})
        pinhole = TargetLocator.for_cube(ProjectiveCameraModel(camera.projection), 0.0, 25.0, TargetDetector(config))
        assert np.linalg.norm(pinhole.locate(raw).point_mm - CUBE_MM) > 3.0
        mask = masks[-1]
        assert mask.encoding == "mono8" and (mask.width, mask.height) == (640, 480)
        assert 50 < np.count_nonzero(np.frombuffer(bytes(mask.data), np.uint8)) < 5000
        assert from_msg(to_msg(raw, targets[-1].header.stamp, "x")).shape == (480, 640, 3)
    finally:
        probe.close()
        out = stop(node)
    assert "Traceback" not in out, out


def test_bad_thresholds_are_refused_with_the_parameter_named():
    node = start("-m", "ros_nodes.target_node", "--ros-args", "-p", "hsv_saturation:=[200, 100]")
    out = stop(node, timeout=30) if node.wait(timeout=60) is None else node.communicate()[0]
    assert "colour threshold parameters" in out and "saturation" in out, out


def test_a_red_mug_is_no_target_on_the_wire_and_the_learner_cuts_the_step():
    """A second red blob of 1.3 times the cube's area: /target/status says no target and why, the reward carries
    target_found false with the reason, and the learner's env raises NoTarget (an EnvFault: the workspace cuts the
    episode and retries after a reset) instead of returning the step. The probe plays the driver and cameras."""
    from geometry_msgs.msg import PointStamped

    from ros_nodes.ros_env import NoTarget, RosReacherEnv

    camera = top_camera()
    scene = draw_cube(background(), camera, np.array([220.0, 40.0, 12.5]), 25.0)
    scene = draw_cube(scene, camera, np.array([250.0, -120.0, 12.5]), 25.0 * 1.14)  # the mug: 1.3x the area
    small = np.zeros((100, 100, 3), np.uint8)
    node = start("-m", "ros_nodes.target_node")
    probe = Probe()
    env = RosReacherEnv(node_name="no_target_env", step_timeout_s=10.0)
    stop_feed = threading.Event()
    try:
        cal_topic, raw_topic = contract.calibration("top"), contract.image_raw("top")
        cal_pub = probe.node.create_publisher(cal_topic.type, cal_topic.name, cal_topic.qos_pub)
        img_pub = probe.node.create_publisher(raw_topic.type, raw_topic.name, raw_topic.qos_pub)
        small_pubs = [probe.node.create_publisher(contract.image_small(c).type, contract.image_small(c).name,
                                                  contract.image_small(c).qos_pub) for c in contract.CAMERAS]
        pose_pub = probe.node.create_publisher(contract.POSE.type, contract.POSE.name, contract.POSE.qos_pub)
        result_pub = probe.node.create_publisher(contract.COMMAND_RESULT.type, contract.COMMAND_RESULT.name,
                                                 contract.COMMAND_RESULT.qos_pub)
        statuses = []
        probe.node.create_subscription(contract.TARGET_STATUS.type, contract.TARGET_STATUS.name, statuses.append,
                                       contract.TARGET_STATUS.qos_sub)
        cal_pub.publish(to_camera_info(SimpleNamespace(image_size=(640, 480), model=ProjectiveCameraModel(
            camera.projection)), probe.node.get_clock().now().to_msg()))

        def pose(stamp):
            msg = PointStamped()
            msg.header.stamp, msg.header.frame_id = stamp, contract.BASE_FRAME
            msg.point.x, msg.point.y, msg.point.z = 0.15, -0.2, 0.16
            pose_pub.publish(msg)

        moved = []

        def feed():  # the cameras: the mug scene and small frames, every 0.1 s
            while not stop_feed.wait(0.1):
                now = probe.node.get_clock().now().to_msg()
                img_pub.publish(to_msg(scene, now, "top_camera"))
                for pub in small_pubs:
                    pub.publish(to_msg(small, now, "camera"))
                if moved:  # and, as the driver does, the pose periodically (its subscribers take it best effort:
                    pose(now)  # one sample may be lost on a loaded host)

        def drive(move):  # the driver: every move done at once, its pose published
            reached = probe.node.get_clock().now().to_msg()
            result = DiagnosticStatus(level=DiagnosticStatus.OK, name="uarm", message="done", values=[
                KeyValue(key="command_stamp", value=contract.stamp_to_str(move.header.stamp)),
                KeyValue(key="reached_stamp", value=contract.stamp_to_str(reached)),
                KeyValue(key="reason", value="done")])
            moved.append(reached)
            pose(reached)
            result_pub.publish(result)

        probe.node.create_subscription(contract.MOVE.type, contract.MOVE.name, drive, contract.MOVE.qos_sub)
        threading.Thread(target=feed, daemon=True).start()
        status = wait_for(lambda: statuses and statuses[-1], 60, "a target status")
        assert status.level == DiagnosticStatus.ERROR and "two cube-sized blobs" in status.message, status.message
        wait_for(lambda: env.move_pub.get_subscription_count() > 0, 30, "the probe's driver")
        with pytest.raises(NoTarget, match="no target for step 1: two cube-sized blobs"):
            env.step(np.zeros(3, np.float32))
        reward = {kv.key: kv.value for kv in env._reward.status[0].values}
        assert reward["target_found"] == "False" and "another red object" in reward["target_reason"], reward
        assert env.stats["no_target"] == 1 and env.stats["steps"] == 0  # not a transition
    finally:
        stop_feed.set()
        env.close()
        probe.close()
        out = stop(node)
    assert "Traceback" not in out, out
