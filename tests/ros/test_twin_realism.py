"""The ROS stack on the realistic twin (``--set twin.realism=true``): lens distortion, noise, camera latency and
an arm whose reported position is off by about a millimetre. The calibration node still accepts its map with
its default quality gates (the settle step and the exposure-time stamps keep moving frames out), and the reset
then finds the cube through that map, drops it and finds it again."""

from __future__ import annotations

import pytest

from calibration.storage import load_calibration
from ros_nodes import contract
from tests.ros.helpers import Probe, assert_jpeg_of_raw, start, stop, wait_for
from tests.ros.stop_harness import call_async


@pytest.mark.slow
def test_the_realistic_twin_stack_calibrates_with_the_default_gates_and_resets(tmp_path):
    logs = tmp_path / "logs"
    proc = start("-m", "sslrl", "up", "twin", "--only", "twin,target,calibration,reset", "--quiet",
                 "--log-dir", str(logs),
                 "--set", "twin.realism=true", "--set", "twin.seed=1", "--set", "twin.real_time=false",
                 "--set", "twin.small_size=48", "--set", "twin.small_rate_hz=2.0", "--set", "twin.raw_rate_hz=5.0",
                 "--set", f"calibration.directory={tmp_path}")
    probe = Probe("realism_probe")
    try:
        client = probe.node.create_client(contract.CALIBRATE.type, contract.CALIBRATE.name)
        wait_for(client.service_is_ready, 120, contract.CALIBRATE.name)
        future, done = call_async(client, contract.CALIBRATE.type.Request())
        assert done.wait(400), "the calibration did not answer in 400 s"
        response = future.result()
        reset = None
        if response.success:
            client = probe.node.create_client(contract.RESET.type, contract.RESET.name)
            wait_for(client.service_is_ready, 60, contract.RESET.name)
            future, done = call_async(client, contract.RESET.type.Request())
            assert done.wait(300), "the reset did not answer in 300 s"
            reset = future.result()
    finally:
        probe.close()
        stop(proc)
    twin_log = (logs / "twin.log").read_text()
    assert "realistic twin (seed 1): camera latency top" in twin_log, twin_log[-2000:]
    assert response.success, response.message + "\n" + (logs / "calibration.log").read_text()[-3000:]
    assert reset.success, reset.message + "\n" + (logs / "reset.log").read_text()[-3000:]
    calibration = load_calibration(tmp_path / "twin_top.yaml", camera="top", image_size=(640, 480))
    assert calibration.quality.heldout_mm.max <= 5.0
    # The node's on-table check ran through the arm (6 spots by default) and passed the default gates.
    assert calibration.quality.on_table_mm is not None and calibration.quality.on_table_mm.count == 6
    for log in logs.glob("*.log"):
        assert "Traceback" not in log.read_text(), log.name


def test_realistic_twin_frames_are_stamped_when_they_were_exposed():
    """Each frame's stamp is its exposure time: at least the camera's latency before it arrives (the frame shows
    the scene as it was then), as the camera node stamps with its measured latency_s subtracted."""
    import sim_twin
    from sim_twin.realism import RealismConfig
    from uarm.safety import load_safety_geometry

    table_mm = load_safety_geometry().table_z_m * 1000.0
    twin = sim_twin.UArmTwin(sim_twin.TwinConfig(fast_render=True, table_height_mm=table_mm,
                                                 realism=RealismConfig()), seed=4)
    latency_s = twin.camera_latency_s("top")  # the node's twin draws the same with the same seed
    assert latency_s >= 0.05
    node = start("-m", "ros_nodes.twin_node", "--ros-args", "-p", "realism:=true", "-p", "seed:=4",
                 "-p", "raw_rate_hz:=2.0", "-p", "small_rate_hz:=2.0", "-p", "small_size:=32")
    probe = Probe("stamp_probe")
    ages, raw, jpeg = [], [], []

    def on_raw(msg) -> None:
        ages.append((probe.node.get_clock().now().nanoseconds - contract.stamp_to_ns(msg.header.stamp)) / 1e9)
        raw.append(msg)

    try:
        topic, jpeg_topic = contract.image_raw("top"), contract.image_compressed("top")
        probe.node.create_subscription(topic.type, topic.name, on_raw, topic.qos_sub)
        probe.node.create_subscription(jpeg_topic.type, jpeg_topic.name, jpeg.append, jpeg_topic.qos_sub)
        wait_for(lambda: len(ages) >= 3 and jpeg, 60, "three raw frames of the realistic twin and a JPEG")
    finally:
        probe.close()
        out = stop(node)
    assert f"seed 4): camera latency top {latency_s * 1000.0:.0f} ms" in out, out[-2000:]
    assert min(ages) >= latency_s, (ages, latency_s)
    assert_jpeg_of_raw(jpeg, raw, max_per_s=5.0)  # the twin's JPEG: its raw frames, jpeg_rate_hz 5
