"""Projective camera model between robot coordinates (mm) and image pixels, and its robust fit.

The map of the paper ("2D<->3D map") is a full 3x4 projection matrix ``P`` fitted by the normalised DLT
(Hartley & Zisserman, alg. 7.1) inside RANSAC and refined by Levenberg-Marquardt on the reprojection error.
A 3x4 matrix needs no intrinsics, which the real USB cameras do not come with. When intrinsics and lens
distortion are known (``LensDistortion``, from ``calibration.intrinsics``), ``fit_lens_camera`` fits only the
camera's pose in the arm's frame (6 parameters instead of 11: RANSAC over ``solvePnP``, then Levenberg-Marquardt
on the raw-pixel reprojection error) and the model is ``K [R | t]`` with the distortion around it. In both
cases pixels are undistorted before the projective part and distorted after it, so every pixel coordinate
that enters or leaves this module is a raw image pixel.

Pixel convention: OpenCV's, the centre of the top-left pixel is (0, 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from calibration.errors import CalibrationError

MIN_POINTS_FOR_FIT = 6  # a 3x4 projection has 11 degrees of freedom, each point gives 2 equations


@dataclass(frozen=True)
class LensDistortion:
    """Known intrinsics and OpenCV distortion coefficients (k1, k2, p1, p2[, k3...]) of one camera."""

    camera_matrix: np.ndarray
    dist_coeffs: np.ndarray

    def __post_init__(self) -> None:
        matrix = np.asarray(self.camera_matrix, dtype=np.float64)
        coeffs = np.asarray(self.dist_coeffs, dtype=np.float64).reshape(-1)
        if matrix.shape != (3, 3) or not np.all(np.isfinite(matrix)):
            raise ValueError(f"camera_matrix must be a finite 3x3 matrix, got shape {matrix.shape}")
        if coeffs.size not in (4, 5, 8, 12, 14) or not np.all(np.isfinite(coeffs)):
            raise ValueError(f"dist_coeffs must have 4, 5, 8, 12 or 14 finite entries, got {coeffs.size}")
        object.__setattr__(self, "camera_matrix", matrix)
        object.__setattr__(self, "dist_coeffs", coeffs)

    def undistort_pixels(self, pixels: np.ndarray) -> np.ndarray:
        """Raw (distorted) pixels -> ideal pinhole pixels with the same camera matrix."""
        pts = np.asarray(pixels, dtype=np.float64).reshape(-1, 1, 2)
        # The default is a fixed 5 iterations, visibly wrong towards the corners; iterate to convergence.
        criteria = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 50, 1e-10)
        ideal = cv2.undistortPoints(
            pts, self.camera_matrix, self.dist_coeffs, R=None, P=self.camera_matrix, criteria=criteria
        )
        return ideal.reshape(-1, 2)

    def raw_to_ideal_maps(self, width: int, height: int) -> tuple[np.ndarray, np.ndarray]:
        """For every raw pixel, where it lies in the ideal pinhole image: ``cv2.remap`` maps that turn a
        pinhole rendering into what this lens records (how the realistic twin distorts its frames)."""
        u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
        ideal = self.undistort_pixels(np.column_stack([u.ravel(), v.ravel()]))
        return (
            ideal[:, 0].reshape(height, width).astype(np.float32),
            ideal[:, 1].reshape(height, width).astype(np.float32),
        )

    def distort_pixels(self, pixels: np.ndarray) -> np.ndarray:
        """Ideal pinhole pixels -> raw (distorted) pixels."""
        pts = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        rays = np.linalg.solve(self.camera_matrix, np.column_stack([pts, np.ones(len(pts))]).T).T
        raw, _ = cv2.projectPoints(
            rays / rays[:, 2:3], np.zeros(3), np.zeros(3), self.camera_matrix, self.dist_coeffs
        )
        return raw.reshape(-1, 2)


@dataclass(frozen=True)
class ResidualStats:
    """Summary of per-point errors (pixels or millimetres, as the caller says)."""

    count: int
    rms: float
    mean: float
    median: float
    max: float

    @classmethod
    def from_errors(cls, errors: np.ndarray) -> ResidualStats:
        e = np.asarray(errors, dtype=np.float64).reshape(-1)
        if e.size == 0:
            return cls(0, float("nan"), float("nan"), float("nan"), float("nan"))
        return cls(
            int(e.size), float(np.sqrt(np.mean(e**2))), float(e.mean()), float(np.median(e)), float(e.max())
        )


@dataclass(frozen=True)
class ProjectiveCameraModel:
    """``pixel ~ P @ [x, y, z, 1]`` with optional lens distortion around it.

    ``P`` is scaled so that its third row has a unit-norm rotation part and points in front of the camera
    have positive depth: then ``(P @ X)[2]`` is the depth of ``X`` in mm along the optical axis.
    """

    projection: np.ndarray
    lens: LensDistortion | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.projection, dtype=np.float64)
        if p.shape != (3, 4) or not np.all(np.isfinite(p)):
            raise ValueError(f"projection must be a finite 3x4 matrix, got shape {p.shape}")
        scale = np.linalg.norm(p[2, :3])
        if scale < 1e-12:
            raise ValueError("projection has a degenerate third row (camera at infinity is not supported)")
        object.__setattr__(self, "projection", p / scale)

    def depth_mm(self, points_mm: np.ndarray) -> np.ndarray:
        """Signed depth of robot points along the optical axis; negative means behind the camera."""
        pts = _as_points3(points_mm)
        return pts @ self.projection[2, :3] + self.projection[2, 3]

    def project(self, points_mm: np.ndarray) -> np.ndarray:
        """Robot points (N, 3) or (3,) in mm -> raw pixels (N, 2) or (2,); NaN behind the camera."""
        single = np.ndim(points_mm) == 1
        pts = _as_points3(points_mm)
        ideal = _project(self.projection, pts)
        ideal[self.depth_mm(pts) <= 0] = np.nan
        pixels = ideal if self.lens is None else _map_finite(self.lens.distort_pixels, ideal)
        return pixels[0] if single else pixels

    def back_project_at_height(self, pixels: np.ndarray, z_mm: float | np.ndarray) -> np.ndarray:
        """Raw pixels (N, 2) or (2,) and known heights -> robot points (N, 3) or (3,) on the planes z = z_mm.

        Returns NaN where the viewing ray is parallel to the plane or the plane lies behind the camera.
        """
        single = np.ndim(pixels) == 1
        px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
        ideal = px if self.lens is None else _map_finite(self.lens.undistort_pixels, px)
        z = np.broadcast_to(np.asarray(z_mm, dtype=np.float64), (len(px),))
        p = self.projection
        # u * (p2 . X) = p0 . X and v * (p2 . X) = p1 . X, linear in (x, y) once z is fixed.
        rows_u = p[0][None, :] - ideal[:, 0:1] * p[2][None, :]
        rows_v = p[1][None, :] - ideal[:, 1:2] * p[2][None, :]
        a = np.stack([rows_u[:, :2], rows_v[:, :2]], axis=1)  # (N, 2, 2)
        b = -np.stack([rows_u[:, 2] * z + rows_u[:, 3], rows_v[:, 2] * z + rows_v[:, 3]], axis=1)
        det = np.linalg.det(a)
        scale = np.abs(a).max(axis=(1, 2))
        ok = np.abs(det) > 1e-10 * scale**2
        xy = np.full((len(px), 2), np.nan)
        if np.any(ok):
            xy[ok] = np.linalg.solve(a[ok], b[ok][..., None])[..., 0]
        points = np.column_stack([xy, z])
        points[self.depth_mm(np.nan_to_num(points)) <= 0] = np.nan
        return points[0] if single else points

    def camera_centre_mm(self) -> np.ndarray:
        """Optical centre in robot coordinates (the null vector of P)."""
        _, _, vt = np.linalg.svd(self.projection)
        centre = vt[-1]
        return centre[:3] / centre[3]


@dataclass(frozen=True)
class ProjectiveFit:
    """Result of ``fit_projective_camera``: the model, which points it kept and their reprojection errors."""

    model: ProjectiveCameraModel
    inliers: np.ndarray  # bool (N,)
    residuals_px: np.ndarray  # (N,) reprojection error of every input point, inlier or not

    @property
    def inlier_stats(self) -> ResidualStats:
        return ResidualStats.from_errors(self.residuals_px[self.inliers])


def fit_projective_camera(
    points_mm: np.ndarray,
    pixels: np.ndarray,
    lens: LensDistortion | None = None,
    ransac_threshold_px: float = 2.0,
    max_iterations: int = 1000,
    confidence: float = 0.999,
    seed: int = 0,
    radial_image_size: tuple[int, int] | None = None,
) -> ProjectiveFit:
    """Fit a 3x4 projection to robot points and their raw pixels, robust to wrong detections.

    Without a lens model and with ``radial_image_size`` (w, h), the fit also estimates radial distortion
    (k1, k2) about the image centre, jointly with ``P``: an uncalibrated wide webcam (k1 = -0.3) otherwise
    leaves tens of pixels of residual in the image corners. The estimate is stored as a ``LensDistortion``
    whose camera matrix is only the normalisation (focal = half the image diagonal).

    Raises CalibrationError when the points cannot determine a camera (too few, all in one plane,
    or no consensus among them).
    """
    world, px = _fit_inputs(points_mm, pixels, "a camera")
    spread = np.linalg.svd(world - world.mean(axis=0), compute_uv=False)
    if spread[2] < 1e-3 * spread[0]:
        raise CalibrationError(
            "all tag positions lie (nearly) in one plane, which leaves the camera "
            "undetermined: use poses at several heights and positions"
        )
    ideal = px if lens is None else lens.undistort_pixels(px)

    rng = np.random.default_rng(seed)
    n = len(world)
    best_inliers = np.zeros(n, dtype=bool)
    needed, iteration = max_iterations, 0
    while iteration < min(needed, max_iterations):
        iteration += 1
        sample = rng.choice(n, MIN_POINTS_FOR_FIT, replace=False)
        p = _normalised_dlt(world[sample], ideal[sample])
        if p is None:
            continue
        inliers = _reprojection_errors(p, world, ideal) < ransac_threshold_px
        if inliers.sum() > best_inliers.sum():
            best_inliers = inliers
            # Standard adaptive stopping: enough samples to draw one all-inlier set with `confidence`.
            ratio = inliers.mean()
            miss = 1.0 - ratio**MIN_POINTS_FOR_FIT
            needed = 0 if miss <= 0 else int(np.ceil(np.log(1 - confidence) / np.log(max(miss, 1e-12))))
    if best_inliers.sum() < MIN_POINTS_FOR_FIT:
        raise CalibrationError(
            f"no consistent camera found: at most {best_inliers.sum()} of {n} points agree "
            f"within {ransac_threshold_px} px; check that robot positions and tag detections "
            "belong together (wait for the arm to stop before grabbing a frame)"
        )

    inliers = best_inliers
    for _ in range(3):  # re-estimate on the consensus set until it stops changing
        p = _normalised_dlt(world[inliers], ideal[inliers])
        if p is None:
            raise CalibrationError(
                "the inlier points are degenerate for a camera fit: use poses that spread "
                "over the image and over several heights"
            )
        p = _refine_levenberg_marquardt(p, world[inliers], ideal[inliers])
        new_inliers = _reprojection_errors(p, world, ideal) < ransac_threshold_px
        if np.array_equal(new_inliers, inliers) or new_inliers.sum() < MIN_POINTS_FOR_FIT:
            break
        inliers = new_inliers
    if lens is None and radial_image_size is not None:
        return _fit_radial(p, world, px, inliers, radial_image_size, ransac_threshold_px)
    model = ProjectiveCameraModel(_orient(p, world[inliers]), lens)
    residuals = np.linalg.norm(_project(model.projection, world) - ideal, axis=1)
    return ProjectiveFit(model=model, inliers=residuals < ransac_threshold_px, residuals_px=residuals)


def radial_normaliser(image_size: tuple[int, int]) -> np.ndarray:
    """The camera matrix of an estimated radial distortion: image centre, focal = half the image diagonal."""
    w, h = image_size
    f = np.hypot(w, h) / 2.0
    return np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]])


def _radial_distort(ideal: np.ndarray, k: np.ndarray, coeffs: np.ndarray) -> np.ndarray:
    f, cx, cy = k[0, 0], k[0, 2], k[1, 2]
    x, y = (ideal[:, 0] - cx) / f, (ideal[:, 1] - cy) / f
    r2 = x * x + y * y
    factor = 1.0 + coeffs[0] * r2 + coeffs[1] * r2 * r2
    return np.column_stack([cx + f * x * factor, cy + f * y * factor])


def _radial_is_monotonic(k1: float, k2: float) -> bool:
    """r (1 + k1 r^2 + k2 r^4) increases over the image (normalised radius 0..1, the corners at 1)."""
    r2 = np.linspace(0.0, 1.0, 101)
    return bool(np.all(1.0 + 3.0 * k1 * r2 + 5.0 * k2 * r2 * r2 > 0.05))


def _refine_radial(
    start: np.ndarray,
    world: np.ndarray,
    pixels: np.ndarray,
    inliers: np.ndarray,
    k: np.ndarray,
    threshold_px: float,
    n_coeffs: int,
) -> tuple[np.ndarray, np.ndarray]:
    """Least squares over P (12) and the first ``n_coeffs`` of (k1, k2), re-selecting inliers until stable."""
    from scipy.optimize import least_squares  # lazy: only the uncalibrated-lens path needs it

    def full(q: np.ndarray) -> np.ndarray:
        return np.concatenate([q[:12], q[12:], np.zeros(2 - n_coeffs)])

    def residuals(q: np.ndarray, w: np.ndarray, px: np.ndarray) -> np.ndarray:
        ideal = _project(q[:12].reshape(3, 4), w)
        return (_radial_distort(ideal, k, full(q)[12:]) - px).reshape(-1)

    def all_errors(q: np.ndarray) -> np.ndarray:
        err = np.linalg.norm(residuals(q, world, pixels).reshape(-1, 2), axis=1)
        return np.where(np.isfinite(err), err, np.inf)

    params = np.concatenate([start, np.zeros(n_coeffs)])
    for _ in range(8):
        solution = least_squares(residuals, params, args=(world[inliers], pixels[inliers]), method="lm")
        params = solution.x
        params[:12] /= np.linalg.norm(params[:12])
        new_inliers = all_errors(params) < threshold_px
        if np.array_equal(new_inliers, inliers) or new_inliers.sum() < MIN_POINTS_FOR_FIT:
            break
        inliers = new_inliers
    return full(params), inliers


def _fit_radial(
    p: np.ndarray,
    world: np.ndarray,
    pixels: np.ndarray,
    inliers: np.ndarray,
    image_size: tuple[int, int],
    threshold_px: float,
) -> ProjectiveFit:
    """Joint refinement of P and (k1, k2), growing the inlier set as the distortion is found."""
    k = radial_normaliser(image_size)
    start, start_inliers = p.reshape(-1) / np.linalg.norm(p), inliers
    for n_coeffs in (2, 1):  # k1 and k2; k1 alone when the pair bends the image non-monotonically
        params, inliers = _refine_radial(start, world, pixels, start_inliers, k, threshold_px, n_coeffs)
        if _radial_is_monotonic(params[12], params[13]):
            break
    else:
        params, inliers = _refine_radial(start, world, pixels, start_inliers, k, threshold_px, 0)
    lens = LensDistortion(k, np.array([params[12], params[13], 0.0, 0.0, 0.0]))
    model = ProjectiveCameraModel(_orient(params[:12].reshape(3, 4), world[inliers]), lens)
    errors = np.linalg.norm(model.project(world) - pixels, axis=1)
    errors = np.where(np.isfinite(errors), errors, np.inf)
    return ProjectiveFit(model=model, inliers=errors < threshold_px, residuals_px=errors)


def fit_lens_camera(
    points_mm: np.ndarray,
    pixels: np.ndarray,
    lens: LensDistortion,
    ransac_threshold_px: float = 2.0,
    max_iterations: int = 1000,
    confidence: float = 0.999,
) -> ProjectiveFit:
    """Fit the pose of a camera with known intrinsics and distortion to robot points and their raw pixels.

    RANSAC over EPnP samples, then ``solvePnPRefineLM`` on the consensus set (iterated until the inlier set
    stops changing). Residuals are raw-pixel reprojection errors. Raises CalibrationError when the points
    cannot determine a pose or no consensus exists.
    """
    world, px = _fit_inputs(points_mm, pixels, "the camera's pose")
    k, dist = lens.camera_matrix, lens.dist_coeffs
    ok, rvec, tvec, found = cv2.solvePnPRansac(
        world, px, k, dist, iterationsCount=max_iterations, reprojectionError=float(ransac_threshold_px),
        confidence=confidence, flags=cv2.SOLVEPNP_EPNP,
    )
    if not ok or found is None or len(found) < MIN_POINTS_FOR_FIT:
        raise CalibrationError(
            f"no consistent camera pose found: at most {0 if found is None else len(found)} of {len(world)} "
            f"points agree within {ransac_threshold_px} px; check that the intrinsics belong to this camera "
            "and resolution and that robot positions and tag detections belong together"
        )
    inliers = np.zeros(len(world), dtype=bool)
    inliers[np.asarray(found).reshape(-1)] = True
    for _ in range(5):
        rvec, tvec = cv2.solvePnPRefineLM(world[inliers], px[inliers], k, dist, rvec, tvec)
        projected, _ = cv2.projectPoints(world, rvec, tvec, k, dist)
        residuals = np.linalg.norm(projected.reshape(-1, 2) - px, axis=1)
        new_inliers = residuals < ransac_threshold_px
        if np.array_equal(new_inliers, inliers) or new_inliers.sum() < MIN_POINTS_FOR_FIT:
            break
        inliers = new_inliers
    rotation, _ = cv2.Rodrigues(rvec)
    projection = k @ np.hstack([rotation, np.asarray(tvec, dtype=np.float64).reshape(3, 1)])
    model = ProjectiveCameraModel(_orient(projection, world[inliers]), lens)
    residuals = np.linalg.norm(model.project(world) - px, axis=1)
    residuals = np.where(np.isfinite(residuals), residuals, np.inf)
    return ProjectiveFit(model=model, inliers=residuals < ransac_threshold_px, residuals_px=residuals)


def back_projection_errors_mm(
    model: ProjectiveCameraModel, points_mm: np.ndarray, pixels: np.ndarray
) -> np.ndarray:
    """3-D error of "pixel + known height -> point" against the true points, per point (mm)."""
    world = _as_points3(points_mm)
    estimate = model.back_project_at_height(np.asarray(pixels, dtype=np.float64).reshape(-1, 2), world[:, 2])
    return np.linalg.norm(estimate - world, axis=1)


# --------------------------------------------------------------------------------------------- internals


def _as_points3(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim == 1:
        pts = pts[None, :]
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"robot points must have shape (N, 3) or (3,), got {np.shape(points)}")
    return pts


def _fit_inputs(points_mm, pixels, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Robot points (N, 3) and pixels (N, 2) checked for a fit: same count, finite, enough of them."""
    world = _as_points3(points_mm)
    px = np.asarray(pixels, dtype=np.float64).reshape(-1, 2)
    if len(world) != len(px):
        raise ValueError(f"got {len(world)} robot points but {len(px)} pixels")
    if not (np.all(np.isfinite(world)) and np.all(np.isfinite(px))):
        raise ValueError("robot points and pixels must be finite")
    if len(world) < MIN_POINTS_FOR_FIT:
        raise CalibrationError(
            f"{len(world)} point pairs cannot determine {what} (need at least "
            f"{MIN_POINTS_FOR_FIT}, better 30+): add poses where the tag is visible"
        )
    return world, px


def _map_finite(fn, pixels: np.ndarray) -> np.ndarray:
    out = np.full_like(pixels, np.nan)
    ok = np.all(np.isfinite(pixels), axis=1)
    if np.any(ok):
        out[ok] = fn(pixels[ok])
    return out


def _project(p: np.ndarray, world: np.ndarray) -> np.ndarray:
    h = world @ p[:, :3].T + p[:, 3]
    with np.errstate(divide="ignore", invalid="ignore"):
        return h[:, :2] / h[:, 2:3]


def _reprojection_errors(p: np.ndarray, world: np.ndarray, pixels: np.ndarray) -> np.ndarray:
    err = np.linalg.norm(_project(p, world) - pixels, axis=1)
    return np.where(np.isfinite(err), err, np.inf)


def _similarity_normaliser(points: np.ndarray) -> np.ndarray:
    """Hartley normalisation: centroid to the origin, mean distance sqrt(dim)."""
    dim = points.shape[1]
    centroid = points.mean(axis=0)
    mean_dist = np.linalg.norm(points - centroid, axis=1).mean()
    s = np.sqrt(dim) / max(mean_dist, 1e-12)
    t = np.eye(dim + 1)
    t[:dim, :dim] *= s
    t[:dim, dim] = -s * centroid
    return t


def _normalised_dlt(world: np.ndarray, pixels: np.ndarray) -> np.ndarray | None:
    t_world, t_px = _similarity_normaliser(world), _similarity_normaliser(pixels)
    xw = np.column_stack([world, np.ones(len(world))]) @ t_world.T
    xp = np.column_stack([pixels, np.ones(len(pixels))]) @ t_px.T
    zeros = np.zeros_like(xw)
    rows_u = np.hstack([xw, zeros, -xp[:, 0:1] * xw])
    rows_v = np.hstack([zeros, xw, -xp[:, 1:2] * xw])
    a = np.vstack([rows_u, rows_v])
    _, s, vt = np.linalg.svd(a)
    if len(s) >= 11 and s[10] < 1e-9 * s[0]:
        return None  # degenerate sample: the solution is not unique
    p_norm = vt[-1].reshape(3, 4)
    p = np.linalg.solve(t_px, p_norm @ t_world)
    return p / np.linalg.norm(p)


def _refine_levenberg_marquardt(
    p: np.ndarray, world: np.ndarray, pixels: np.ndarray, iterations: int = 50
) -> np.ndarray:
    """Minimise the sum of squared reprojection errors over the 12 entries of P (scale fixed by norm)."""
    xh = np.column_stack([world, np.ones(len(world))])
    params = p.reshape(-1) / np.linalg.norm(p)
    lam = 1e-3

    def residuals(q: np.ndarray) -> np.ndarray:
        return (_project(q.reshape(3, 4), world) - pixels).reshape(-1)

    r = residuals(params)
    cost = r @ r
    for _ in range(iterations):
        pm = params.reshape(3, 4)
        h = xh @ pm.T
        w = h[:, 2:3]
        uv = h[:, :2] / w
        jac = np.zeros((len(world), 2, 12))
        jac[:, 0, 0:4] = xh / w
        jac[:, 1, 4:8] = xh / w
        jac[:, 0, 8:12] = -uv[:, 0:1] * xh / w
        jac[:, 1, 8:12] = -uv[:, 1:2] * xh / w
        j = jac.reshape(-1, 12)
        jtj, jtr = j.T @ j, j.T @ r
        improved = False
        while lam < 1e12:
            step = np.linalg.solve(jtj + lam * np.diag(np.diag(jtj) + 1e-12), -jtr)
            candidate = params + step
            candidate /= np.linalg.norm(candidate)
            r_new = residuals(candidate)
            cost_new = r_new @ r_new
            if np.isfinite(cost_new) and cost_new < cost:
                params, r, lam, improved = candidate, r_new, max(lam / 10, 1e-12), True
                converged = cost - cost_new < 1e-12 * max(cost, 1e-30)
                cost = cost_new
                break
            lam *= 10
        if not improved or converged:
            break
    return params.reshape(3, 4)


def _orient(p: np.ndarray, world: np.ndarray) -> np.ndarray:
    """Flip the sign of P so that the calibration points have positive depth."""
    depth = world @ p[2, :3] + p[2, 3]
    return -p if np.median(depth) < 0 else p
