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
