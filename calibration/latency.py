"""A camera's latency from the arm moving the tag while the camera watches (``sslrl doctor --latency``).

The camera stamps a frame when the host reads it; the frame shows the world some time L earlier (the middle of
its exposure plus the transfer). The arm reports where its tool is, stamped when the report arrived. For a
candidate lag L, the tag's image position in every frame read at time t must then be one smooth function of the
arm's reported position at t - L. So the estimate is the L that minimises the residual of a least-squares fit
of the tag's pixel position to a quadratic function of the (interpolated) reported position: no calibration
is needed, the arm's acceleration profile does not matter (its reported trajectory is used as it was), and the
back-and-forth moves make a wrong lag visible as a velocity-dependent residual that no function of position
can absorb. The fit also has one offset per axis that follows the direction of the arm's last movement along
it: backlash makes the reported position lead the link in the direction of motion, a constant offset through
each stroke and the pause after it, which would otherwise pass for a few milliseconds of lag. Sub-frame
resolution comes from interpolating the pose stream at any lag. The uncertainty is the jackknife standard error
over contiguous blocks of the recording.

No ROS and no torch: the recording comes from ``sslrl.bringup.latency`` (twin or robot).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import minimize_scalar

MIN_MOTION_MM = 5.0  # the arm must move at least this far during the recording
MIN_FRAMES = 20
BACKLASH_HYSTERESIS_MM = 1.0


class LatencyError(ValueError):
    """The recording cannot give a latency (too few frames, no motion, or lags outside the searched range)."""


@dataclass(frozen=True)
class LatencyEstimate:
    latency_s: float  # read time minus the time the frame shows (what the camera node's latency_s subtracts)
    uncertainty_s: float  # jackknife standard error over blocks of the recording
    residual_px: float  # RMS of the tag's fit at the estimated lag
    frames: int  # frames used (tag found, inside the pose stream, not an outlier)
    blocks: int

    def yaml_line(self) -> str:
        return f"latency_s: {self.latency_s:.3f}"

    def summary(self) -> str:
        return (f"{self.latency_s * 1000.0:.1f} +- {self.uncertainty_s * 1000.0:.1f} ms "
                f"({self.frames} frames, fit residual {self.residual_px:.2f} px)")


def motion_direction(pose_xyz: np.ndarray, hysteresis_mm: float = BACKLASH_HYSTERESIS_MM) -> np.ndarray:
    """Per sample and axis, the sign of the arm's last movement of more than ``hysteresis_mm`` along that axis
    (0 before the first): which side of its backlash the arm is on."""
    out = np.zeros_like(pose_xyz)
    for axis in range(pose_xyz.shape[1]):
        anchor, sign = pose_xyz[0, axis], 0.0
        for k, value in enumerate(pose_xyz[:, axis]):
            if sign > 0:
                anchor = max(anchor, value)
            elif sign < 0:
                anchor = min(anchor, value)
            if value > anchor + hysteresis_mm and sign <= 0:
                anchor, sign = value, 1.0
            elif value < anchor - hysteresis_mm and sign >= 0:
                anchor, sign = value, -1.0
            out[k, axis] = sign
        out[:, axis] -= out[:, axis].mean()  # keeps the features independent of the constant term
    return out


def _features(xyz: np.ndarray, direction: np.ndarray, centre: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """1, x, y, z and their quadratic terms, of the position centred and scaled (for conditioning), and the
    direction of the last movement along each axis."""
    p = (xyz - centre) / scale
    x, y, z = p.T
    return np.column_stack([np.ones(len(p)), x, y, z, x * x, y * y, z * z, x * y, x * z, y * z, direction])


class _Alignment:
    """The residual of the tag's image track against the pose stream shifted by a lag."""

    def __init__(self, pose_t: np.ndarray, pose_xyz: np.ndarray, frame_t: np.ndarray, frame_uv: np.ndarray):
        self.pose = PchipInterpolator(pose_t, pose_xyz, axis=0, extrapolate=False)
        self.pose_t, self.direction = pose_t, motion_direction(pose_xyz)
        self.frame_t, self.frame_uv = frame_t, frame_uv
        self.centre = pose_xyz.mean(axis=0)
        self.scale = np.maximum(pose_xyz.std(axis=0), 1.0)

    def residuals(self, lag_s: float, rows: np.ndarray) -> np.ndarray:
        shown_at = self.frame_t[rows] - lag_s
        direction = self.direction[np.clip(np.searchsorted(self.pose_t, shown_at, "right") - 1, 0, None)]
        features = _features(self.pose(shown_at), direction, self.centre, self.scale)
        coefficients, *_ = np.linalg.lstsq(features, self.frame_uv[rows], rcond=None)
        return np.linalg.norm(features @ coefficients - self.frame_uv[rows], axis=1)

    def cost(self, lag_s: float, rows: np.ndarray) -> float:
        return float(np.mean(self.residuals(lag_s, rows) ** 2))

    def best_lag(self, rows: np.ndarray, low_s: float, high_s: float, step_s: float) -> float:
        grid = np.arange(low_s, high_s + 0.5 * step_s, step_s)
        costs = [self.cost(lag, rows) for lag in grid]
        best = int(np.argmin(costs))
        bounds = (grid[max(best - 1, 0)], grid[min(best + 1, len(grid) - 1)])
        refined = minimize_scalar(lambda lag: self.cost(lag, rows), bounds=bounds, method="bounded",
                                  options={"xatol": 1e-5})
        return float(refined.x)


def estimate_latency(pose_t, pose_xyz, frame_t, frame_uv, *, max_latency_s: float = 0.4,
                     min_latency_s: float = 0.0, pose_delay_s: float = 0.0, step_s: float = 0.002,
                     blocks: int = 8, outlier_factor: float = 5.0) -> LatencyEstimate:
    """The lag between a camera's frames and the arm's reported poses.

    ``pose_t``/``pose_xyz``: the arm's reported tool positions (mm) and the times they were read (s);
    ``pose_delay_s``: how long before its read time a report was taken (e.g. its transmission time on the
    serial line), subtracted from ``pose_t``. ``frame_t``/``frame_uv``: read time of each frame (same clock)
    and the tag's pixel position in it, NaN where it was not found. Lags are searched in
    [``min_latency_s``, ``max_latency_s``]. Frames whose residual is over ``outlier_factor`` times the median
    (a mis-detected tag) are dropped once and the lag fitted again.
    """
    pose_t = np.asarray(pose_t, float) - float(pose_delay_s)
    pose_xyz = np.asarray(pose_xyz, float)
    frame_t, frame_uv = np.asarray(frame_t, float), np.asarray(frame_uv, float)
    if pose_xyz.shape != (len(pose_t), 3) or frame_uv.shape != (len(frame_t), 2):
        raise LatencyError("poses must be (N,) times with (N, 3) positions and frames (M,) times with (M, 2) pixels")
    if not 0.0 <= min_latency_s < max_latency_s:
        raise LatencyError(f"the lag range [{min_latency_s}, {max_latency_s}] s is empty or negative")
    order = np.argsort(pose_t)
    pose_t, pose_xyz = pose_t[order], pose_xyz[order]
    keep = np.concatenate([[True], np.diff(pose_t) > 0])  # repeated stamps: keep the first reading
    pose_t, pose_xyz = pose_t[keep], pose_xyz[keep]
    if len(pose_t) < 4 or np.ptp(pose_xyz, axis=0).max() < MIN_MOTION_MM:
        raise LatencyError(f"the arm's reports span under {MIN_MOTION_MM:g} mm: it did not move while recording")
    found = np.isfinite(frame_uv).all(axis=1) & np.isfinite(frame_t)
    inside = (frame_t - max_latency_s >= pose_t[0]) & (frame_t - min_latency_s <= pose_t[-1])
    rows = np.flatnonzero(found & inside)
    if len(rows) < MIN_FRAMES:
        raise LatencyError(f"only {len(rows)} frames show the tag while the arm reported its pose "
                           f"({int(found.sum())} of {len(frame_t)} found it); at least {MIN_FRAMES} are needed")
    alignment = _Alignment(pose_t, pose_xyz, frame_t, frame_uv)
    lag = alignment.best_lag(rows, min_latency_s, max_latency_s, step_s)
    residuals = alignment.residuals(lag, rows)
    inliers = residuals <= outlier_factor * max(float(np.median(residuals)), 0.05)
    if not inliers.all():
        rows = rows[inliers]
        lag = alignment.best_lag(rows, min_latency_s, max_latency_s, step_s)
    for edge in (min_latency_s, max_latency_s):
        if abs(lag - edge) < step_s:
            raise LatencyError(f"the best lag {lag * 1000.0:.0f} ms is at the edge of the searched range "
                               f"[{min_latency_s * 1000.0:.0f}, {max_latency_s * 1000.0:.0f}] ms")
    # Jackknife over contiguous blocks (neighbouring frames' errors are correlated, blocks are nearly not).
    chunks = np.array_split(rows, min(blocks, len(rows) // 5))
    window = (max(min_latency_s, lag - 0.05), min(max_latency_s, lag + 0.05))
    leave_one_out = np.array([
        alignment.best_lag(np.setdiff1d(rows, chunk), *window, step_s) for chunk in chunks
    ])
    g = len(chunks)
    uncertainty = float(np.sqrt((g - 1) / g * np.sum((leave_one_out - leave_one_out.mean()) ** 2)))
    rms = float(np.sqrt(alignment.cost(lag, rows)))
    return LatencyEstimate(lag, uncertainty, rms, int(len(rows)), g)
