"""The latency estimator on synthetic recordings with a known lag: a projected tag track against a pose stream."""

from __future__ import annotations

import numpy as np
import pytest

from calibration.latency import LatencyError, estimate_latency


def _trajectory(t: np.ndarray, rng: np.random.Generator, backlash_mm: float = 0.0) -> np.ndarray:
    """Back-and-forth moves with smooth (cosine) speed profiles of random length and pauses, in mm; with
    backlash, the reported position leads by ``backlash_mm`` per axis in the direction of the last move."""
    centre = np.array([250.0, -80.0, 60.0])
    knots, points, now = [0.0], [centre.copy()], 0.0
    while now < t[-1] + 1.0:
        now += rng.uniform(0.1, 0.3)  # pause
        knots.append(now)
        points.append(points[-1])
        now += rng.uniform(0.3, 0.8)  # the move
        knots.append(now)
        points.append(centre + rng.uniform(-30.0, 30.0, 3))
    knots, points = np.array(knots), np.array(points)
    index = np.clip(np.searchsorted(knots, t) - 1, 0, len(knots) - 2)
    s = (t - knots[index]) / (knots[index + 1] - knots[index])
    s = 0.5 - 0.5 * np.cos(np.pi * s)
    moved = np.sign(np.diff(points, axis=0))
    for k in range(1, len(moved)):  # a pause keeps the direction of the move before it
        moved[k] = np.where(moved[k] == 0, moved[k - 1], moved[k])
    return points[index] + s[:, None] * (points[index + 1] - points[index]) + backlash_mm * moved[index]


def _project(xyz: np.ndarray) -> np.ndarray:
    """A pinhole 500 mm above the tag, tilted: a projection that is not affine over the moves."""
    eye = np.array([250.0, -300.0, 500.0])
    d = xyz - eye
    return np.column_stack([320.0 + 600.0 * d[:, 0] / -d[:, 2], 240.0 + 600.0 * (d[:, 1] + 0.3 * d[:, 2]) / -d[:, 2]])


def _recording(lag_s: float, seed: int, seconds: float = 8.0, fps: float = 30.0, pose_hz: float = 50.0,
               backlash_mm: float = 0.0):
    rng = np.random.default_rng(seed)
    pose_t = np.arange(0.0, seconds, 1.0 / pose_hz) + rng.uniform(0, 0.002, int(np.ceil(seconds * pose_hz)))
    frame_t = np.arange(0.5, seconds, 1.0 / fps)
    truth = lambda t: _trajectory(t, np.random.default_rng(seed))  # noqa: E731 - one trajectory per seed
    pose_xyz = _trajectory(pose_t, np.random.default_rng(seed), backlash_mm) + rng.normal(0.0, 0.2, (len(pose_t), 3))
    shown_at = frame_t - lag_s + rng.uniform(-0.01, 0.01, len(frame_t))  # per-frame jitter of the delivery
    frame_uv = _project(truth(shown_at)) + rng.normal(0.0, 0.3, (len(frame_t), 2))
    return pose_t, pose_xyz, frame_t, frame_uv


@pytest.mark.parametrize(("lag_s", "seed"), [(0.05, 0), (0.087, 1), (0.13, 2), (0.21, 3)])
def test_a_known_lag_is_found_to_a_few_milliseconds(lag_s, seed) -> None:
    estimate = estimate_latency(*_recording(lag_s, seed))
    assert estimate.latency_s == pytest.approx(lag_s, abs=0.004)
    assert 0.0 < estimate.uncertainty_s < 0.005
    assert abs(estimate.latency_s - lag_s) < 4 * estimate.uncertainty_s + 0.001
    assert estimate.residual_px < 1.0 and estimate.frames > 150
    assert estimate.yaml_line() == f"latency_s: {estimate.latency_s:.3f}"


def test_backlash_in_the_reported_position_does_not_pass_for_lag() -> None:
    estimate = estimate_latency(*_recording(0.09, 7, backlash_mm=0.5))
    assert estimate.latency_s == pytest.approx(0.09, abs=0.004)


def test_the_pose_reports_own_delay_is_accounted_for() -> None:
    pose_t, pose_xyz, frame_t, frame_uv = _recording(0.08, 4)
    late = estimate_latency(pose_t + 0.01, pose_xyz, frame_t, frame_uv)  # reports read 10 ms after the reading
    assert late.latency_s == pytest.approx(0.07, abs=0.004)
    corrected = estimate_latency(pose_t + 0.01, pose_xyz, frame_t, frame_uv, pose_delay_s=0.01)
    assert corrected.latency_s == pytest.approx(0.08, abs=0.004)


def test_missed_and_mis_detected_frames_do_not_move_the_estimate() -> None:
    pose_t, pose_xyz, frame_t, frame_uv = _recording(0.1, 5)
    rng = np.random.default_rng(0)
    frame_uv[rng.choice(len(frame_t), 60, replace=False)] = np.nan  # tag not found (blur)
    frame_uv[rng.choice(len(frame_t), 5, replace=False)] += 80.0  # another blob taken for the tag
    estimate = estimate_latency(pose_t, pose_xyz, frame_t, frame_uv)
    assert estimate.latency_s == pytest.approx(0.1, abs=0.005)
    assert estimate.frames < len(frame_t) - 60


def test_a_recording_that_cannot_give_a_latency_says_why() -> None:
    pose_t, pose_xyz, frame_t, frame_uv = _recording(0.1, 6)
    with pytest.raises(LatencyError, match="did not move"):
        estimate_latency(pose_t, np.tile(pose_xyz[:1], (len(pose_t), 1)), frame_t, frame_uv)
    with pytest.raises(LatencyError, match="frames show the tag"):
        estimate_latency(pose_t, pose_xyz, frame_t, np.full_like(frame_uv, np.nan))
    with pytest.raises(LatencyError, match="edge of the searched range"):
        estimate_latency(pose_t, pose_xyz, frame_t, frame_uv, max_latency_s=0.06)
