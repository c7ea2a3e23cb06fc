"""The calibration routine of the paper: move the tagged arm, read its coordinates, detect the tag, fit a map.

Two steps, kept apart so that a refused fit never throws away the collected data:
``collect_tag_samples`` drives the arm through the poses and records (robot point, pixel) pairs per camera;
``fit_camera_calibration`` splits one camera's pairs into training and held-out sets, fits the projective
model robustly and measures it on the held-out tag positions, refusing a fit that misses the quality bar.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from calibration.camera_model import (
    LensDistortion,
    ResidualStats,
    back_projection_errors_mm,
    fit_projective_camera,
)
from calibration.errors import CalibrationError
from calibration.images import check_rgb_image, image_size
from calibration.interfaces import Arm, CameraSource, as_camera_source
from calibration.storage import CalibrationQuality, CameraCalibration, utc_now_iso
from calibration.tags import TagDetector


@dataclass(frozen=True)
class PoseGrid:
    """Tool-point poses over the uArm's front workspace, in polar form because its reach is an annulus.

    Defaults follow the safe box of the reference notes (stretch 150-300 mm, |base angle| <= 60 deg).
    """

    stretch_mm: tuple[float, float] = (160.0, 290.0)
    angle_deg: tuple[float, float] = (-50.0, 50.0)
    heights_mm: tuple[float, ...] = (30.0, 70.0, 110.0, 150.0)
    n_stretch: int = 5
    n_angle: int = 5
    jitter_mm: float = 6.0  # random offsets so held-out points are not on the lattice the fit saw

    def poses(self, seed: int = 0) -> np.ndarray:
        """(n_stretch * n_angle * len(heights), 3) tool-point targets in mm, robot frame."""
        if self.n_stretch < 1 or self.n_angle < 1 or not self.heights_mm:
            raise ValueError("a pose grid needs at least one stretch, one angle and one height")
        rng = np.random.default_rng(seed)
        stretch = np.linspace(*self.stretch_mm, self.n_stretch)
        angle = np.deg2rad(np.linspace(*self.angle_deg, self.n_angle))
        s, a, z = np.meshgrid(stretch, angle, np.asarray(self.heights_mm, dtype=float), indexing="ij")
        pts = np.column_stack([(s * np.cos(a)).ravel(), (s * np.sin(a)).ravel(), z.ravel()])
        return pts + rng.uniform(-self.jitter_mm, self.jitter_mm, pts.shape)


@dataclass
class CameraSamples:
    """(robot point, pixel) pairs of one camera; the robot point is the measured tip plus the tag offset."""

    camera: str
    image_size: tuple[int, int] | None = None
    points_mm: list[np.ndarray] = field(default_factory=list)
    pixels: list[np.ndarray] = field(default_factory=list)
    decision_margins: list[float] = field(default_factory=list)
    missed_poses: int = 0  # poses where this camera did not see the tag

    def __len__(self) -> int:
        return len(self.points_mm)

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.points_mm, dtype=float).reshape(-1, 3), np.asarray(self.pixels, float).reshape(
            -1, 2
        )


@dataclass
class TagCollection:
    """What one run of the routine collected."""

    cameras: dict[str, CameraSamples]
    unreachable_poses: list[np.ndarray] = field(default_factory=list)
    visited_poses: int = 0


@dataclass(frozen=True)
class QualityThresholds:
    """The bar a fit must pass to be saved. Defaults are the project targets for the twin at 640x480."""

    min_points: int = 24
    ransac_threshold_px: float = 2.0
    max_outlier_fraction: float = 0.2
    max_reprojection_rms_px: float = 1.0
    max_heldout_mean_mm: float = 2.0
    max_heldout_max_mm: float = 5.0


def collect_tag_samples(
    arm: Arm,
    cameras: Mapping[str, CameraSource | Callable[[], np.ndarray]],
    poses: Sequence[np.ndarray] | np.ndarray,
    tag_id: int,
    tag_offset_mm: Sequence[float],
    detector: TagDetector | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> TagCollection:
    """Visit every pose, read the arm's measured position and detect the tag in each camera.

    Unreachable poses (the arm raises ValueError, as the twin's UnreachableError does) are skipped and
    listed. The robot point of a sample uses the *measured* position, not the commanded one.
    """
    if not cameras:
        raise ValueError("give at least one camera to calibrate")
    detector = detector or TagDetector()
    sources = {name: as_camera_source(cam) for name, cam in cameras.items()}
    offset = np.asarray(tag_offset_mm, dtype=float).reshape(3)
    is_reachable = getattr(arm, "is_reachable", None)
    collection = TagCollection({name: CameraSamples(name) for name in sources})
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)
    for index, target in enumerate(poses):
        if progress is not None:
            progress(index, len(poses))
        if callable(is_reachable) and not is_reachable(target):
            collection.unreachable_poses.append(target)
            continue
        try:
            arm.move_to(target)
        except ValueError:
            collection.unreachable_poses.append(target)
            continue
        collection.visited_poses += 1
        tag_point = np.asarray(arm.position_mm(), dtype=float).reshape(3) + offset
        for name, source in sources.items():
            frame = check_rgb_image(source.grab(), f"frame of camera {name!r}")
            samples = collection.cameras[name]
            size = image_size(frame)
            if samples.image_size is None:
                samples.image_size = size
            elif samples.image_size != size:
                raise ValueError(
                    f"camera {name!r} changed resolution from {samples.image_size} to {size} "
                    "during calibration; fix the camera mode and rerun"
                )
            detection = detector.detect_id(frame, tag_id)
            if detection is None:
                samples.missed_poses += 1
                continue
            samples.points_mm.append(tag_point)
            samples.pixels.append(detection.center_px)
            samples.decision_margins.append(detection.decision_margin)
    return collection


def fit_camera_calibration(
    samples: CameraSamples,
    tag_id: int,
    tag_offset_mm: Sequence[float],
    thresholds: QualityThresholds = QualityThresholds(),
    heldout_fraction: float = 0.25,
    lens: LensDistortion | None = None,
    seed: int = 0,
    source: str = "",
) -> CameraCalibration:
    """Fit one camera's map on a random part of its samples and measure it on the rest.

    Raises CalibrationError, saying why and what to do, when there are too few detections, too many
    outliers, or residuals above the thresholds.
    """
    if not 0.0 < heldout_fraction < 1.0:
        raise ValueError(f"heldout_fraction must be in (0, 1), got {heldout_fraction}")
    name = samples.camera
    seen, missed = len(samples), samples.missed_poses
    advice = (
        "add more poses, make sure the tag faces this camera and is not cut off by the image border, "
        "and improve the lighting (no glare on the tag)"
    )
    if seen < thresholds.min_points or samples.image_size is None:
        raise CalibrationError(
            f"camera {name!r}: only {seen} tag detections ({missed} poses without a "
            f"detection), need at least {thresholds.min_points}: {advice}"
        )
    points, pixels = samples.arrays()
    rng = np.random.default_rng(seed)
    order = rng.permutation(seen)
    n_heldout = max(1, int(round(heldout_fraction * seen)))
    heldout, train = order[:n_heldout], order[n_heldout:]

    fit = fit_projective_camera(
        points[train], pixels[train], lens=lens, ransac_threshold_px=thresholds.ransac_threshold_px, seed=seed
    )
    outliers = int((~fit.inliers).sum())
    if outliers > thresholds.max_outlier_fraction * len(train):
        raise CalibrationError(
            f"camera {name!r}: {outliers} of {len(train)} tag detections disagree with the "
            f"fitted camera by more than {thresholds.ransac_threshold_px} px; the arm may "
            "not have settled before the frame was taken, or the tag is misdetected: "
            f"{advice}"
        )
    reprojection = fit.inlier_stats
    if reprojection.rms > thresholds.max_reprojection_rms_px:
        raise CalibrationError(
            f"camera {name!r}: reprojection RMS {reprojection.rms:.2f} px exceeds "
            f"{thresholds.max_reprojection_rms_px} px; blur, a loose camera or lens "
            f"distortion without known intrinsics: {advice}"
        )

    heldout_px = np.linalg.norm(fit.model.project(points[heldout]) - pixels[heldout], axis=1)
    good = heldout_px < thresholds.ransac_threshold_px
    heldout_mm = back_projection_errors_mm(fit.model, points[heldout][good], pixels[heldout][good])
    mm_stats = ResidualStats.from_errors(heldout_mm)
    if mm_stats.count == 0:
        raise CalibrationError(
            f"camera {name!r}: none of the {n_heldout} held-out detections fits the model: {advice}"
        )
    if mm_stats.mean > thresholds.max_heldout_mean_mm or mm_stats.max > thresholds.max_heldout_max_mm:
        raise CalibrationError(
            f"camera {name!r}: held-out 3-D error mean {mm_stats.mean:.2f} mm / max "
            f"{mm_stats.max:.2f} mm exceeds {thresholds.max_heldout_mean_mm} / "
            f"{thresholds.max_heldout_max_mm} mm; the camera sees the workspace at too "
            f"shallow an angle or from too far: {advice}, or move the camera"
        )
    quality = CalibrationQuality(
        points_collected=seen,
        points_used=int(fit.inliers.sum()),
        outliers_rejected=outliers,
        heldout_points=int(good.sum()),
        heldout_rejected=int((~good).sum()),
        reprojection_px=reprojection,
        heldout_px=ResidualStats.from_errors(heldout_px[good]),
        heldout_mm=mm_stats,
    )
    offset = tuple(float(v) for v in np.asarray(tag_offset_mm, dtype=float).reshape(3))
    return CameraCalibration(
        camera=name,
        image_size=samples.image_size,
        model=fit.model,
        quality=quality,
        tag_id=int(tag_id),
        tag_offset_mm=offset,
        created_utc=utc_now_iso(),
        source=source,
    )


def format_quality_report(calibration: CameraCalibration) -> str:
    """One human-readable block per camera for the CLI."""
    q = calibration.quality
    w, h = calibration.image_size
    return (
        f"camera {calibration.camera} ({w}x{h}): {q.points_used} points used, {q.outliers_rejected} "
        f"outliers rejected (of {q.points_collected} detections)\n"
        f"  reprojection RMS {q.reprojection_px.rms:.3f} px (max {q.reprojection_px.max:.3f} px)\n"
        f"  held-out ({q.heldout_points} points, {q.heldout_rejected} rejected): 3-D error mean "
        f"{q.heldout_mm.mean:.3f} mm, max {q.heldout_mm.max:.3f} mm; reprojection mean "
        f"{q.heldout_px.mean:.3f} px"
    )
