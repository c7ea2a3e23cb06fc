"""Debug images on the twin stack: the target node's annotated frame, the calibration's tag detections, and
``sslrl snapshot`` writing them as PNG files."""

from __future__ import annotations

import shutil
import threading

import imageio.v2 as imageio
import numpy as np
import pytest

from calibration import overlays
from ros_nodes import contract
from ros_nodes.images import from_msg
from sslrl.bringup.doctor import ROOT
from tests.ros.helpers import FAST_STACK, Probe, sslrl, start, stop, wait_for


@pytest.mark.slow
def test_debug_images_and_snapshot_on_the_twin_stack(tmp_path):
    shutil.copy(ROOT / "config" / "calibration" / "twin_top.yaml", tmp_path / "twin_top.yaml")
    stack = start("-m", "sslrl", "up", "twin", "--only", "twin,target,calibration", "--quiet",
                  "--log-dir", str(tmp_path / "logs"), *FAST_STACK, "--set", f"calibration.directory={tmp_path}",
                  "--set", "calibration.heights_m=[0.08]", "--set", "calibration.grid=[2,2]")
    probe = Probe("debug_probe")
    try:
        target_debug, calibration_debug = [], []
        probe.node.create_subscription(contract.TARGET_DEBUG.type, contract.TARGET_DEBUG.name, target_debug.append,
                                       contract.TARGET_DEBUG.qos_sub)
        probe.node.create_subscription(contract.CALIBRATION_DEBUG.type, contract.CALIBRATION_DEBUG.name,
                                       calibration_debug.append, contract.CALIBRATION_DEBUG.qos_sub)
        wait_for(lambda: target_debug, 60, "an image on /target/debug_image")
        assert from_msg(target_debug[-1]).shape == (480, 640, 3)

        def with_the_cube() -> bool:  # the first images may precede the calibration: "no target" with its reason
            return (from_msg(target_debug[-1]) == overlays.BBOX_COLOUR).all(axis=-1).sum() > 50

        wait_for(with_the_cube, 60, "a /target/debug_image with the cube's bbox and centroid")
        image = from_msg(target_debug[-1])
        assert (image == overlays.BOX_COLOUR).all(axis=-1).sum() > 200  # the move box
        assert (image[: 2 * overlays.BANNER_HEIGHT_PX] == overlays.TEXT_COLOUR).all(axis=-1).sum() > 100

        # A short calibration run (4 poses: too few to fit, enough to see its detections).
        client = probe.node.create_client(contract.CALIBRATE.type, contract.CALIBRATE.name)
        wait_for(client.service_is_ready, 30, "/calibration/run")
        done = threading.Event()
        client.call_async(contract.CALIBRATE.type.Request()).add_done_callback(lambda _f: done.set())
        wait_for(lambda: any((from_msg(m) == overlays.TAG_COLOUR).all(axis=-1).sum() > 50 for m in calibration_debug),
                 120, "a tag drawn on /calibration/debug_image")
        assert calibration_debug[0].header.frame_id == "top"
        assert done.wait(120), "/calibration/run did not answer"

        proc = sslrl("snapshot", "--out", str(tmp_path / "snap"), "--seconds", "10", timeout=60)
        assert proc.returncode == 0, proc.stdout + proc.stderr
        for name in ("top_image_raw", "front_image_raw", "target_debug_image"):
            png = imageio.imread(tmp_path / "snap" / f"{name}.png")
            assert png.shape == (480, 640, 3) and png.dtype == np.uint8, name
        assert "/calibration/debug_image: no frame" in proc.stdout  # published only while calibrating
    finally:
        probe.close()
        stop(stack)
    for log in (tmp_path / "logs").glob("*.log"):
        assert "Traceback" not in log.read_text(), log.name
