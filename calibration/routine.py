"""The calibration routine of the paper: move the tagged arm, read its coordinates, detect the tag, fit a map.

Two steps, kept apart so that a refused fit never throws away the collected data:
``collect_tag_samples`` drives the arm through the poses and records (robot point, pixel) pairs per camera;
``fit_camera_calibration`` splits one camera's pairs into training and held-out sets, fits the projective
model robustly and measures it on the held-out tag positions, refusing a fit that misses the quality bar.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from calibration.camera_model import (
    LensDistortion,
    ResidualStats,
    back_projection_errors_mm,
    fit_lens_camera,
    fit_projective_camera,
)
from calibration.errors import CalibrationError
from calibration.images import check_rgb_image, image_size
from calibration.interfaces import Arm, CameraSource, as_camera_source
from calibration.storage import CalibrationQuality, CameraCalibration, utc_now_iso
from calibration.tags import TagDetector
from calibration.target import TargetLocator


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
    # Commanded tool height of every visited pose, and whether this camera saw the tag there: which heights
    # it sees the tag at, for the advice when it has too few points.
    pose_heights_mm: list[float] = field(default_factory=list)
    pose_seen: list[bool] = field(default_factory=list)
    seen_targets_mm: list[np.ndarray] = field(default_factory=list)  # commanded poses where it saw the tag

    def seen_by_height(self) -> str:
        """"30 mm 2/25, 70 mm 8/25, ...": detections per commanded tool height (empty when none recorded)."""
        heights = np.round(np.asarray(self.pose_heights_mm, float), -1)
        seen = np.asarray(self.pose_seen, bool)
        return ", ".join(f"{h:.0f} mm {int(seen[heights == h].sum())}/{int((heights == h).sum())}"
                         for h in np.unique(heights))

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
    top_up_poses: int = 0  # extra poses tried for cameras short of points (``TopUp``), visited or not


@dataclass(frozen=True)
class QualityThresholds:
    """The bar a fit must pass to be saved (every figure is a node parameter and a CLI option).

    The defaults come from ``benchmarks/derive_quality_gates.py`` (README, "Calibration quality gates"): the
    99th percentile, rounded up, of each figure over simulated fits with an arm that misreports its position
    by 1.5 mm per axis (2.6 mm RMS, inside the uArm's reported 1-3 mm repeatability) and 0.3 px tag-detection
    noise, on the twin's two cameras and an ordinary 75 degree webcam (k1 = -0.3) above and in front of the
    arm. Held-out figures are large on an oblique camera because its "truth" is the arm's own noisy report,
    seen at a grazing angle; the on-table figures gate the camera that finds the cube. A wrong map (a camera
    bumped during the collection, frames grabbed before the arm settled) is refused by tens of mm.
    """

    min_points: int = 24
    ransac_threshold_px: float = 12.0  # a wrong detection or an unsettled arm is tens of px off
    max_outlier_fraction: float = 0.2
    max_reprojection_rms_px: float = 4.0
    max_heldout_mean_mm: float = 7.0  # over EVERY held-out point, the rejected ones included
    max_heldout_max_mm: float = 19.0
    max_heldout_rejected_fraction: float = 0.2  # held-out points beyond ransac_threshold_px
    max_on_table_mean_mm: float = 3.5  # detector error at the cube's height, cube placed by the arm
    max_on_table_max_mm: float = 7.0
    # The height the map implies for the on-table detections, minus the cube's: a tag offset wrong in z. A warning,
    # not a refusal: from a few spots it is noisy (a good realistic-twin fit read +15.1 mm), while the on-table gates
    # above already bound the error the reward sees.
    max_on_table_height_error_mm: float = 15.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"quality threshold {f.name} must be a finite number > 0, got {value!r}")
        for name in ("max_outlier_fraction", "max_heldout_rejected_fraction"):
            if getattr(self, name) >= 1.0:
                raise ValueError(f"quality threshold {name} must be below 1, got {getattr(self, name)}")

    @classmethod
    def from_dict(cls, doc: Mapping[str, float]) -> QualityThresholds:
        """Build from a mapping of field names (unknown names are an error that lists the known ones)."""
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(doc) - known)
        if unknown:
            raise ValueError(f"unknown calibration quality thresholds {unknown}; known: {sorted(known)}")
        return cls(**{k: (int(v) if k == "min_points" else float(v)) for k, v in doc.items()})


@dataclass(frozen=True)
class TopUp:
    """Extra poses for a camera that saw the tag too rarely on the grid: near the poses where it did see it.

    An oblique or blurry camera (the twin's front camera through the webcam profile: 5 to 22 detections on the
    default grid, against the 24 the gate needs) sees the tag only from some heights and places; more poses
    there collect its points without a second grid. Off with ``max_poses`` 0."""

    min_points: int = 24
    """Top up while a camera that saw the tag at least once has fewer points (the gate's ``min_points``)."""
    margin: int = 8
    """Points beyond ``min_points`` to aim for, so that the held-out split keeps enough to fit."""
    max_poses: int = 48
    jitter_mm: float = 12.0

    def __post_init__(self) -> None:
        if self.min_points < 1 or self.margin < 0 or self.max_poses < 0 or self.jitter_mm < 0:
            raise ValueError(f"TopUp needs min_points >= 1 and margin, max_poses, jitter_mm >= 0, got {self}")


def collect_tag_samples(
    arm: Arm,
    cameras: Mapping[str, CameraSource | Callable[[], np.ndarray]],
    poses: Sequence[np.ndarray] | np.ndarray,
    tag_id: int,
    tag_offset_mm: Sequence[float],
    detector: TagDetector | None = None,
    progress: Callable[[int, int], None] | None = None,
    settle: Callable[[], None] | None = None,
    top_up: TopUp | None = None,
    seed: int = 0,
) -> TagCollection:
    """Visit every pose, read the arm's measured position and detect the tag in each camera.

    ``settle`` runs after each move returned (the arm stopped) and before the position is read and frames
    are grabbed: it waits out the arm's ringing and the cameras' latency, so every frame was exposed after
    the stop (the camera sources return frames stamped after their call).

    Unreachable poses (the arm raises ValueError, as the twin's UnreachableError does) are skipped and
    listed. The robot point of a sample uses the *measured* position, not the commanded one.

    ``top_up``: after the poses, extra poses (``seed`` draws them) near the commanded poses where a camera short
    of points saw the tag, until every such camera has ``min_points + margin`` or ``max_poses`` were tried.
    """
    if not cameras:
        raise ValueError("give at least one camera to calibrate")
    detector = detector or TagDetector()
    sources = {name: as_camera_source(cam) for name, cam in cameras.items()}
    offset = np.asarray(tag_offset_mm, dtype=float).reshape(3)
    is_reachable = getattr(arm, "is_reachable", None)
    collection = TagCollection({name: CameraSamples(name) for name in sources})
    poses = np.asarray(poses, dtype=float).reshape(-1, 3)

    def visit(target: np.ndarray) -> None:
        if callable(is_reachable) and not is_reachable(target):
            collection.unreachable_poses.append(target)
            return
        try:
            arm.move_to(target)
        except ValueError:
            collection.unreachable_poses.append(target)
            return
        collection.visited_poses += 1
        if settle is not None:
            settle()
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
            samples.pose_heights_mm.append(float(target[2]))
            samples.pose_seen.append(detection is not None)
            if detection is None:
                samples.missed_poses += 1
                continue
            samples.points_mm.append(tag_point)
            samples.pixels.append(detection.center_px)
            samples.decision_margins.append(detection.decision_margin)
            samples.seen_targets_mm.append(np.array(target, dtype=float))

    for index, target in enumerate(poses):
        if progress is not None:
            progress(index, len(poses))
        visit(target)
    if top_up is not None and top_up.max_poses > 0:
        rng = np.random.default_rng(seed + 1)
        goal = top_up.min_points + top_up.margin
        for _ in range(top_up.max_poses):
            short = [s for s in collection.cameras.values() if 0 < len(s) < goal]
            if not short:
                break
            samples = min(short, key=len)  # the camera furthest from its goal picks the next pose
            near = samples.seen_targets_mm[int(rng.integers(len(samples.seen_targets_mm)))]
            jitter = rng.uniform(-top_up.jitter_mm, top_up.jitter_mm, 3) * (1.0, 1.0, 0.5)
            collection.top_up_poses += 1
            visit(near + jitter)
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
    estimate_radial: bool = True,
) -> CameraCalibration:
    """Fit one camera's map on a random part of its samples and measure it on the rest.

    With ``lens`` (intrinsics from ``sslrl calibrate intrinsics``) only the camera's pose is fitted; without
    it, a 3x4 map with a radial distortion estimate (``estimate_radial``) or a plain 3x4 map.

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
        where = samples.seen_by_height()
        where = (f"; it saw the tag at tool heights {where}: add poses at the heights and over the part of the "
                 "workspace it sees (heights_m and grid, or --heights and --grid), or aim it at the workspace; "
                 if where else ": ")
        raise CalibrationError(
            f"camera {name!r}: only {seen} tag detections ({missed} poses without a "
            f"detection), need at least {thresholds.min_points}{where}{advice}"
        )
    points, pixels = samples.arrays()
    rng = np.random.default_rng(seed)
    order = rng.permutation(seen)
    n_heldout = max(1, int(round(heldout_fraction * seen)))
    heldout, train = order[:n_heldout], order[n_heldout:]

    if lens is None:
        fit = fit_projective_camera(
            points[train],
            pixels[train],
            ransac_threshold_px=thresholds.ransac_threshold_px,
            seed=seed,
            radial_image_size=samples.image_size if estimate_radial else None,
        )
    else:
        fit = fit_lens_camera(points[train], pixels[train], lens, ransac_threshold_px=thresholds.ransac_threshold_px)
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
            f"distortion without known intrinsics (`sslrl calibrate intrinsics`): {advice}"
        )

    # Every held-out point counts: the ones far from the model are counted, gated and stay in the figures.
    heldout_px = np.linalg.norm(fit.model.project(points[heldout]) - pixels[heldout], axis=1)
    heldout_px = np.where(np.isfinite(heldout_px), heldout_px, np.inf)
    good = heldout_px < thresholds.ransac_threshold_px
    rejected = int((~good).sum())
    if rejected > thresholds.max_heldout_rejected_fraction * n_heldout:
        raise CalibrationError(
            f"camera {name!r}: {rejected} of {n_heldout} held-out detections are more than "
            f"{thresholds.ransac_threshold_px} px from the fitted camera (allowed "
            f"{thresholds.max_heldout_rejected_fraction:.0%}): {advice}"
        )
    heldout_mm = back_projection_errors_mm(fit.model, points[heldout], pixels[heldout])
    heldout_mm = np.where(np.isfinite(heldout_mm), heldout_mm, np.inf)
    mm_stats = ResidualStats.from_errors(heldout_mm)
    if not (mm_stats.mean <= thresholds.max_heldout_mean_mm and mm_stats.max <= thresholds.max_heldout_max_mm):
        raise CalibrationError(
            f"camera {name!r}: held-out 3-D error over all {n_heldout} held-out points mean {mm_stats.mean:.2f} "
            f"mm / max {mm_stats.max:.2f} mm exceeds {thresholds.max_heldout_mean_mm} / "
            f"{thresholds.max_heldout_max_mm} mm; the camera sees the workspace at too "
            f"shallow an angle or from too far: {advice}, or move the camera"
        )
    quality = CalibrationQuality(
        points_collected=seen,
        points_used=int(fit.inliers.sum()),
        outliers_rejected=outliers,
        heldout_points=int(good.sum()),
        heldout_rejected=rejected,
        reprojection_px=reprojection,
        heldout_px=ResidualStats.from_errors(heldout_px),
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


class CubePlacer(Protocol):
    """Something that puts the cube on the table at a spot and says where it believes the cube's centre is.

    On the robot that is the arm releasing the cube at the spot (its reported position); on the twin the
    cube is set down and the arm's belief carries the twin's arm error.
    """

    def place_cube_at(self, x_mm: float, y_mm: float) -> np.ndarray: ...


def measure_on_table_points(
    placer: CubePlacer, camera: CameraSource | Callable[[], np.ndarray], locator: TargetLocator, spots: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(N, 3) where the arm believes it placed the cube, (N, 3) where the detector located it (NaN: not found)."""
    source = as_camera_source(camera)
    believed, located = [], []
    for x, y in np.asarray(spots, dtype=float).reshape(-1, 2):
        believed.append(np.asarray(placer.place_cube_at(float(x), float(y)), dtype=float).reshape(3))
        location = locator.locate(check_rgb_image(source.grab(), "on-table check frame"))
        located.append(np.asarray(location.point_mm, float) if location.found else np.full(3, np.nan))
    return np.asarray(believed).reshape(-1, 3), np.asarray(located).reshape(-1, 3)


def measure_on_table(
    placer: CubePlacer, camera: CameraSource | Callable[[], np.ndarray], locator: TargetLocator, spots: np.ndarray
) -> np.ndarray:
    """Detector error (mm, 3-D) at each spot; inf where the cube was not found."""
    believed, located = measure_on_table_points(placer, camera, locator, spots)
    errors = np.linalg.norm(located - believed, axis=1)
    return np.where(np.isfinite(errors), errors, np.inf)


def on_table_height_error_mm(model, believed_mm: np.ndarray, located_mm: np.ndarray) -> float:
    """How far from the cube's height the map puts the on-table detections: the height at which their pixels
    back-project closest (least squares, in x and y) to where the arm placed the cube, minus that height.

    A tag offset wrong in z moves every calibration point by the same amount, so the fit is as good as a right
    one; this height is what shows it, offset by about the error (an oblique camera measures it to ~2 mm, a
    camera looking straight down to ~6 mm: it sees heights only through the scale of the scene).
    """
    from scipy.optimize import minimize_scalar

    believed, located = np.asarray(believed_mm, float).reshape(-1, 3), np.asarray(located_mm, float).reshape(-1, 3)
    pixels = model.project(located)
    z0 = float(believed[:, 2].mean())

    def misfit(z_mm: float) -> float:
        return float(np.sum((model.back_project_at_height(pixels, z_mm)[:, :2] - believed[:, :2]) ** 2))

    return float(minimize_scalar(misfit, bounds=(z0 - 150.0, z0 + 150.0), method="bounded").x - z0)


def gate_on_table(
    calibration: CameraCalibration, errors_mm: np.ndarray, thresholds: QualityThresholds = QualityThresholds(),
    height_error_mm: float | None = None,
) -> CameraCalibration:
    """The calibration with its on-table figures, or CalibrationError when they miss the bar.
    ``height_error_mm``: :func:`on_table_height_error_mm` of the same spots, saved (a warning past its level,
    see :func:`on_table_height_warning`)."""
    errors = np.asarray(errors_mm, dtype=float)
    stats = ResidualStats.from_errors(errors)
    name = calibration.camera
    missed = int((~np.isfinite(errors)).sum())
    if errors.size == 0:
        raise ValueError("the on-table check needs at least one spot")
    if missed:
        raise CalibrationError(
            f"camera {name!r}: the cube was not found at {missed} of {errors.size} on-table spots: tune the "
            "colour thresholds (`sslrl target tune`) or the lighting"
        )
    if not (stats.mean <= thresholds.max_on_table_mean_mm and stats.max <= thresholds.max_on_table_max_mm):
        heldout = calibration.quality.heldout_mm
        limit = (
            "the map's extrapolation from the tag heights down to the table (the held-out error at tag heights "
            f"is only {heldout.mean:.2f} mm): check the tag offset and the table height"
            if stats.mean > 2.0 * heldout.mean
            else "the arm's position error, which the held-out figures show as well"
        )
        raise CalibrationError(
            f"camera {name!r}: cube located with error mean {stats.mean:.2f} mm / max {stats.max:.2f} mm at "
            f"{errors.size} spots, over {thresholds.max_on_table_mean_mm} / {thresholds.max_on_table_max_mm} "
            f"mm; the limit is {limit}"
        )
    quality = dataclasses.replace(calibration.quality, on_table_mm=stats,
                                  on_table_height_error_mm=None if height_error_mm is None else float(height_error_mm))
    return dataclasses.replace(calibration, quality=quality)


def on_table_height_warning(calibration: CameraCalibration,
                            thresholds: QualityThresholds = QualityThresholds()) -> str | None:
    """A warning when the saved on-table height figure is over ``max_on_table_height_error_mm`` (or not a number),
    else None."""
    height = calibration.quality.on_table_height_error_mm
    if height is None or abs(height) <= thresholds.max_on_table_height_error_mm:
        return None
    return (f"camera {calibration.camera!r}: the map puts the cube on the table {height:+.1f} mm off its height "
            f"(over {thresholds.max_on_table_height_error_mm} mm): check the tag offset's z (the tag centre above "
            "the tool tip) and the table height")


def format_quality_report(calibration: CameraCalibration) -> str:
    """One human-readable block per camera for the CLI."""
    q = calibration.quality
    w, h = calibration.image_size
    model_lens = calibration.model.lens
    if model_lens is None:
        lens = "none (plain 3x4 map)"
    else:
        k1, k2 = model_lens.dist_coeffs[:2]
        lens = f"k1 {k1:+.3f}, k2 {k2:+.3f} (normalised focal {model_lens.camera_matrix[0, 0]:.1f} px)"
    return (
        f"camera {calibration.camera} ({w}x{h}): {q.points_used} points used, {q.outliers_rejected} "
        f"outliers rejected (of {q.points_collected} detections)\n"
        f"  reprojection RMS {q.reprojection_px.rms:.3f} px (max {q.reprojection_px.max:.3f} px)\n"
        f"  held-out ({q.heldout_points} points, {q.heldout_rejected} rejected): 3-D error mean "
        f"{q.heldout_mm.mean:.3f} mm, max {q.heldout_mm.max:.3f} mm; reprojection mean "
        f"{q.heldout_px.mean:.3f} px\n"
        f"  lens: {lens}"
        + (
            ""
            if q.on_table_mm is None
            else f"\n  on the table ({q.on_table_mm.count} cube spots): error mean {q.on_table_mm.mean:.3f} mm, "
            f"max {q.on_table_mm.max:.3f} mm"
            + ("" if q.on_table_height_error_mm is None
               else f", height {q.on_table_height_error_mm:+.1f} mm off the cube's")
            + ("" if on_table_height_warning(calibration) is None else " (over the warning level: check the tag "
               "offset's z)")
        )
    )
