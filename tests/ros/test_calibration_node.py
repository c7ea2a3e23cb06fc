"""The calibration node: quality gates as parameters, a saved map with its lens published on the wire."""

from __future__ import annotations

import dataclasses

import numpy as np

from calibration.camera_model import LensDistortion, ProjectiveCameraModel
from calibration.storage import load_calibration, save_calibration
from ros_nodes import contract
from ros_nodes.calibration_msgs import model_from_camera_info
from tests.ros.helpers import ROOT, Probe, start, stop, wait_for


def test_a_saved_map_with_a_lens_is_published_and_read_back(tmp_path):
    saved = load_calibration(ROOT / "config" / "calibration" / "twin_top.yaml")
    k = np.array([[785.0, 0.0, 319.5], [0.0, 785.0, 239.5], [0.0, 0.0, 1.0]])
    lens = LensDistortion(k, np.array([-0.15, 0.03, 0.0, 0.0, 0.0]))
    with_lens = dataclasses.replace(saved, model=ProjectiveCameraModel(saved.model.projection, lens))
    save_calibration(with_lens, tmp_path / "robot_top.yaml")
    node = start("-m", "ros_nodes.calibration_node", "--ros-args", "-p", f"directory:={tmp_path}",
                 "-p", "quality.max_heldout_mean_m:=0.003", "-p", "settle_s:=0.5")
    probe = Probe()
    try:
        topic = contract.calibration("top")
        received = []
        probe.node.create_subscription(topic.type, topic.name, received.append, topic.qos_sub)
        wait_for(lambda: received, 60, "the saved calibration on " + topic.name)
        model = model_from_camera_info(received[-1])
        assert received[-1].distortion_model == "plumb_bob"
        np.testing.assert_allclose(model.lens.dist_coeffs, lens.dist_coeffs)
        point = np.array([250.0, 80.0, 12.5])
        np.testing.assert_allclose(model.project(point), with_lens.model.project(point), atol=1e-6)
    finally:
        probe.close()
        out = stop(node)
    assert "Traceback" not in out, out


def test_a_bad_quality_gate_is_refused_with_its_name():
    node = start("-m", "ros_nodes.calibration_node", "--ros-args", "-p", "quality.max_heldout_mean_m:=-1.0")
    node.wait(timeout=60)
    out = node.communicate()[0]
    assert node.returncode != 0 and "quality.max_heldout_mean_m" in out, out
