"""The ROS stack on the realistic twin (``--set twin.realism=true``): lens distortion, noise, camera latency and
an arm whose reported position is off by about a millimetre. The calibration node still accepts its map with
its default quality gates (the settle step and the exposure-time stamps keep moving frames out), and the reset
then finds the cube through that map, drops it and finds it again."""

from __future__ import annotations

from calibration.storage import load_calibration
from ros_nodes import contract
from tests.ros.helpers import Probe, start, stop, wait_for
from tests.ros.stop_harness import call_async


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
    for log in logs.glob("*.log"):
        assert "Traceback" not in log.read_text(), log.name
