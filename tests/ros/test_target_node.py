"""The target node with colour thresholds as parameters, a lens in its calibration, and its mask image."""

from __future__ import annotations

from types import SimpleNamespace

import cv2
import numpy as np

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
