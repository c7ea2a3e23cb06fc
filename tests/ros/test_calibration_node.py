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


def _twin_and_calibration(tmp_path, *calibration_params: str):
    """The twin node and a calibration node that checks the top camera's new map on the table (3 spots)."""
    twin = start("-m", "ros_nodes.twin_node", "--ros-args", "-p", "real_time:=false", "-p", "raw_rate_hz:=5.0",
                 "-p", "small_rate_hz:=2.0", "-p", "small_size:=32", "-p", "speed_m_per_s:=0.15")
    calibration = start("-m", "ros_nodes.calibration_node", "--ros-args", "-p", f"directory:={tmp_path}",
                        "-p", "prefix:=twin", "-p", "heights_m:=[0.03, 0.08, 0.13]", "-p", "grid:=[4, 3]",
                        "-p", "on_table_spots:=3", *calibration_params)
    return twin, calibration


def _calibrate(timeout_s: float = 240.0):
    from tests.ros.stop_harness import call_async

    probe = Probe("on_table_probe")
    try:
        client = probe.node.create_client(contract.CALIBRATE.type, contract.CALIBRATE.name)
        wait_for(client.service_is_ready, 60, contract.CALIBRATE.name)
        future, done = call_async(client, contract.CALIBRATE.type.Request())
        assert done.wait(timeout_s), f"the calibration did not answer in {timeout_s} s"
        return future.result()
    finally:
        probe.close()


def test_the_node_checks_the_new_map_on_the_table_with_the_cube_the_arm_placed(tmp_path):
    twin, node = _twin_and_calibration(tmp_path)
    try:
        response = _calibrate()
    finally:
        out = stop(node)
        stop(twin)
    assert response.success, response.message + "\n" + out[-3000:]
    assert "on the table (3 cube spots)" in response.message, response.message
    saved = load_calibration(tmp_path / "twin_top.yaml", camera="top")
    on_table = saved.quality.on_table_mm
    assert on_table is not None and on_table.count == 3
    assert on_table.mean <= 2.0 and on_table.max <= 4.0, on_table  # the clean twin: the map's own error
    assert "(the arm's belief), located at" in out and "Traceback" not in out, out[-3000:]


def test_an_on_table_error_over_the_gate_refuses_the_calibration_with_the_figures(tmp_path):
    twin, node = _twin_and_calibration(tmp_path, "-p", "quality.max_on_table_mean_m:=0.00001")
    try:
        response = _calibrate()
    finally:
        out = stop(node)
        stop(twin)
    assert not response.success, response.message
    assert "cube located with error mean" in response.message and "at 3 spots" in response.message, response.message
    assert "over 0.01 / 7.0 mm" in response.message, response.message
    assert not (tmp_path / "twin_top.yaml").exists(), "a refused calibration is not saved"
    assert "Traceback" not in out, out[-3000:]


def test_a_cube_the_check_cannot_find_refuses_the_calibration_in_one_line(tmp_path):
    # Colour thresholds that match nothing in the scene (a cyan cube that is not there).
    twin, node = _twin_and_calibration(tmp_path, "-p", "hsv_hue:=[88, 92]", "-p", "hsv_saturation:=[250, 255]")
    try:
        response = _calibrate()
    finally:
        out = stop(node)
        stop(twin)
    assert not response.success and "\n" not in response.message, response.message
    assert "on-table check failed, nothing saved: the cube was not found" in response.message, response.message
    assert not (tmp_path / "twin_top.yaml").exists()
    assert "Traceback" not in out, out[-3000:]
