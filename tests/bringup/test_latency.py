"""``sslrl doctor --latency``: the realistic twin's camera latency measured by stroking the tag, and its lines."""

from __future__ import annotations

import numpy as np
import pytest

from sim_twin import TAG_ID, TwinConfig, UArmTwin
from sim_twin.realism import RealismConfig
from sslrl.bringup.latency import latency_checks, paste_lines, record_twin, stroke_targets


def test_strokes_go_back_and_forth_around_the_centre() -> None:
    targets = stroke_targets((250.0, -80.0, 50.0), 20.0, strokes=6)
    assert len(targets) == 9  # each axis: one end, the other end, back to the first
    np.testing.assert_allclose(np.linalg.norm(targets - (250.0, -80.0, 50.0), axis=1), 20.0)
    np.testing.assert_allclose(targets[0], targets[2])  # there and back along x
    np.testing.assert_allclose(targets[0] + targets[1], 2 * np.array([250.0, -80.0, 50.0]))
    assert {tuple(np.flatnonzero(np.abs(targets[i] - targets[i + 1]) > 1e-9)) for i in (0, 3, 6)} == {
        (0,), (1,), (2,)}


@pytest.mark.slow  # renders the realistic twin for seconds; the estimator's fast tests are synthetic
def test_the_realistic_twins_top_camera_latency_is_measured_within_15_ms() -> None:
    twin = UArmTwin(TwinConfig(fast_render=True, realism=RealismConfig()), seed=11)
    try:
        recording = record_twin(twin, ("top",), TAG_ID, stroke_targets(strokes=6), fps=20.0, size=(320, 240))
        truth = twin.camera_latency_s("top")
    finally:
        twin.close()
    assert len(recording.pose_t) > 300 and len(recording.frame_t["top"]) > 80
    results, estimates = latency_checks(recording, ("top", "front"), {"top": truth})
    estimate = estimates["top"]
    assert estimate.latency_s == pytest.approx(truth, abs=0.015)
    assert 0.0 < estimate.uncertainty_s < 0.01
    top, front = results
    assert top.ok and f"true latency {truth * 1000.0:.1f} ms" in top.detail
    assert not front.ok and "delivered no frame" in front.detail  # not recorded: said, not guessed
    assert paste_lines(estimates) == [
        "# camera latency: add to each camera node's parameters in config/ros/robot.yaml",
        f"  top_camera: {{..., latency_s: {estimate.latency_s:.3f}}}"]


@pytest.mark.slow  # renders the realistic twin for seconds; the estimator's fast tests are synthetic
def test_the_robot_recording_takes_the_arms_reports_and_each_cameras_frames_over_the_serial_port() -> None:
    """The robot path against the serial emulator (its twin rendered as the camera): the arm's `@3` reports
    become the pose stream, each camera's frames are read in their own thread and the tag found in them."""
    import threading

    from sim_twin.serial_emulator import UArmSerialEmulator
    from sslrl.bringup.latency import record_robot

    lock = threading.Lock()
    emulator = UArmSerialEmulator(dialect="4.x", twin_lock=lock).start()
    try:
        class TwinCamera:
            def __call__(self):
                with lock:
                    return emulator.twin.render("top", 320, 240)

            def close(self):  # its renderer, in the thread that made it
                with lock:
                    emulator.twin.close()

        targets = stroke_targets(strokes=2, amplitude_mm=20.0)
        recording = record_robot(emulator.device_path, {"top": TwinCamera()}, TAG_ID, targets, pause_s=0.2)
    finally:
        emulator.stop()
    t, xyz = np.array(recording.pose_t), np.array(recording.pose_xyz)
    assert len(t) > 20 and np.all(np.diff(t) > 0)
    assert np.ptp(xyz[:, 0]) == pytest.approx(40.0, abs=2.0)  # the x stroke, there and back
    assert 0.0 < recording.pose_delay_s < 0.01  # one report line at 115200 baud
    frame_t, uv = np.array(recording.frame_t["top"]), np.array(recording.frame_uv["top"])
    assert len(frame_t) > 5 and np.isfinite(uv[:, 0]).mean() > 0.8
    assert frame_t[0] >= t[0] - 1.0 and frame_t[-1] <= t[-1] + 1.0  # one clock for poses and frames


def test_doctor_latency_says_what_stopped_it(tmp_path) -> None:
    from tests.ros.helpers import sslrl

    proc = sslrl("doctor", "--latency", "--latency-at", "1,2", timeout=120)
    assert proc.returncode == 2 and "--latency-at must be X,Y,Z in mm, got '1,2'" in proc.stderr
    proc = sslrl("doctor", "--latency", "--port", str(tmp_path / "ttyACM9"), "--cameras", "57", timeout=120)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "[FAIL] camera latency: could not record the arm and cameras: camera 57 could not be opened" in proc.stdout
