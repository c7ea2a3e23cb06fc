"""Derive the calibration quality gates from simulated realistic noise; print one JSON object.

    .venv/bin/python benchmarks/derive_quality_gates.py [--seeds 40] [--arm-sigma 1.5]

For four cameras (the twin's top and front cameras, an ordinary 75 degree webcam with k1 = -0.3 above and in
front of the arm) it simulates the calibration routine at the point level (``calibration.simulated``): the
default pose grid, an arm that misreports each tag position by Gaussian error of ``--arm-sigma`` mm per axis
(1.5 mm = 2.6 mm RMS in 3-D, inside the 1-3 mm repeatability uArm users report), tag detections with 0.3 px
noise, then the project's own fitter with every gate open. The on-table check places the cube at 12 random
spots with the same arm error and a 0.5 px centroid error; it gates the camera that finds the cube (the top
one: the front camera's map, extrapolated from tag heights of 120-240 mm down to the cube at 12.5 mm, is
several mm worse there, which the figures per camera show). The 99th percentile of every figure over all
cameras and seeds, rounded up, is the proposed gate; the same gates are then applied to wrong setups, which
must be refused: a tag offset 20 mm off (caught only on the table), a camera bumped by 2 degrees half-way
through the collection, frames grabbed before the arm settled (each pixel from the previous pose).
A tag offset that is wrong in z moves every point the fit sees by the same amount, so the fit is as good as a
right one (a camera shifted with the points) and only an independent height shows it: the on-table
``on_table_height_error_mm`` is the height at which the map puts the cube detections closest to where the arm
placed them, minus the cube's true centre height (an oblique camera measures it to about 2 mm, a camera
looking straight down to about 6 mm), gated like the other on-table figures.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import cv2
import numpy as np
from scipy.optimize import minimize_scalar

from calibration.camera_model import back_projection_errors_mm
from calibration.errors import CalibrationError
from calibration.routine import CameraSamples, PoseGrid, QualityThresholds, fit_camera_calibration
from calibration.simulated import SimulatedCamera, simulate_samples, webcam_front_camera, webcam_top_camera
from calibration.twin_eval import random_cube_spot

TAG_OFFSET = np.array([0.0, 0.0, 90.0])
CUBE_CENTRE_Z = 12.5
OPEN = QualityThresholds(
    ransac_threshold_px=1e3, max_reprojection_rms_px=1e3, max_heldout_mean_mm=1e3, max_heldout_max_mm=1e3,
    max_outlier_fraction=0.99, max_heldout_rejected_fraction=0.99, max_on_table_mean_mm=1e3,
    max_on_table_max_mm=1e3,
)


def cameras() -> dict[str, SimulatedCamera]:
    return {
        "twin_top": SimulatedCamera.looking_at((230.0, 0.0, 800.0), (230.0, 0.0, 0.0), (1.0, 0.0, 0.0), 41.7),
        "twin_front": SimulatedCamera.looking_at((640.0, -260.0, 300.0), (220.0, 0.0, 40.0), (0, 0, 1.0), 51.5),
        "webcam_top": webcam_top_camera(-0.3),
        "webcam_front": webcam_front_camera(-0.3),
    }


def on_table_errors(model, camera: SimulatedCamera, rng, arm_sigma: float, spots: int = 12):
    """The arm places the cube (with its error) where it believes; the detector sees the true cube.
    (3-D errors at the cube's height, the height the map implies for the detections minus the cube's)."""
    believed = np.array([[*random_cube_spot(rng), CUBE_CENTRE_Z] for _ in range(spots)])
    true = believed + rng.normal(0.0, arm_sigma, believed.shape) * [1, 1, 0]
    pixels = camera.project(true) + rng.normal(0.0, 0.5, (spots, 2))

    def misfit(z_mm: float) -> float:
        return float(np.sum((model.back_project_at_height(pixels, z_mm)[:, :2] - believed[:, :2]) ** 2))

    implied = minimize_scalar(misfit, bounds=(-150.0, 150.0), method="bounded").x
    return back_projection_errors_mm(model, believed, pixels), float(implied - CUBE_CENTRE_Z)


def figures(samples: CameraSamples, camera, rng, arm_sigma, seed, thresholds=OPEN, tag_offset=TAG_OFFSET):
    cal = fit_camera_calibration(samples, 0, tag_offset, thresholds, seed=seed)
    q = cal.quality
    table, height_error = on_table_errors(cal.model, camera, rng, arm_sigma)
    return {
        "reprojection_rms_px": q.reprojection_px.rms,
        "outlier_fraction": q.outliers_rejected / max(1, q.points_used + q.outliers_rejected),
        "heldout_rejected_fraction": q.heldout_rejected / max(1, q.heldout_points + q.heldout_rejected),
        "heldout_mean_mm": q.heldout_mm.mean,
        "heldout_max_mm": q.heldout_mm.max,
        "on_table_mean_mm": float(table.mean()),
        "on_table_max_mm": float(table.max()),
        "on_table_height_error_mm": abs(height_error),
    }


def passes(fig: dict, gates: QualityThresholds, on_table: bool = True) -> bool:
    table_ok = not on_table or (
        fig["on_table_mean_mm"] <= gates.max_on_table_mean_mm and fig["on_table_max_mm"] <= gates.max_on_table_max_mm
        and fig["on_table_height_error_mm"] <= gates.max_on_table_height_error_mm
    )
    return table_ok and (
        fig["reprojection_rms_px"] <= gates.max_reprojection_rms_px
        and fig["outlier_fraction"] <= gates.max_outlier_fraction
        and fig["heldout_rejected_fraction"] <= gates.max_heldout_rejected_fraction
        and fig["heldout_mean_mm"] <= gates.max_heldout_mean_mm
        and fig["heldout_max_mm"] <= gates.max_heldout_max_mm
    )


def wrong_setups(camera: SimulatedCamera, rng, arm_sigma: float, seed: int) -> dict[str, CameraSamples | tuple]:
    tags = PoseGrid().poses(seed) + TAG_OFFSET
    good, _ = simulate_samples(camera, tags, rng, arm_sigma, 0.3)
    # A camera bumped by 2 degrees about its x axis after half of the poses.
    bump, _ = cv2.Rodrigues(np.array([math.radians(2.0), 0.0, 0.0]))
    bumped_camera = dataclasses.replace(camera, rotation=bump @ camera.rotation)
    half = len(tags) // 2
    first, _ = simulate_samples(camera, tags[:half], rng, arm_sigma, 0.3)
    second, _ = simulate_samples(bumped_camera, tags[half:], rng, arm_sigma, 0.3)
    bumped = CameraSamples("top", good.image_size, first.points_mm + second.points_mm, first.pixels + second.pixels)
    lagging = CameraSamples("top", good.image_size, good.points_mm[1:], good.pixels[:-1])
    # The routine's points are the reported tip plus the offset it was given: all 20 mm too high.
    wrong_offset = CameraSamples("top", good.image_size, [p + [0.0, 0.0, 20.0] for p in good.points_mm], good.pixels)
    return {"tag_offset_20mm_off": (wrong_offset, TAG_OFFSET + [0.0, 0.0, 20.0]),
            "camera_bumped_2deg": (bumped, TAG_OFFSET), "arm_not_settled": (lagging, TAG_OFFSET)}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=40)
    parser.add_argument("--arm-sigma", type=float, default=1.5, help="arm position error per axis, mm")
    args = parser.parse_args(argv)
    per_camera: dict[str, dict[str, float]] = {}
    pooled: dict[str, list[float]] = {}
    all_runs: list[tuple[str, dict]] = []
    for name, camera in cameras().items():
        runs = []
        for seed in range(args.seeds):
            rng = np.random.default_rng(seed)
            samples, _ = simulate_samples(camera, PoseGrid().poses(seed) + TAG_OFFSET, rng, args.arm_sigma, 0.3)
            runs.append(figures(samples, camera, rng, args.arm_sigma, seed))
            all_runs.append((name, runs[-1]))
        per_camera[name] = {k: round(float(np.percentile([r[k] for r in runs], 99)), 3) for k in runs[0]}
        for k in runs[0]:
            if k.startswith("on_table") and not name.endswith("_top"):
                continue  # the on-table check gates the camera that finds the cube (the top one)
            pooled.setdefault(k, []).extend(r[k] for r in runs)
    p99 = {k: float(np.percentile(v, 99)) for k, v in pooled.items()}
    gates = QualityThresholds(
        ransac_threshold_px=QualityThresholds().ransac_threshold_px,
        max_outlier_fraction=QualityThresholds().max_outlier_fraction,
        max_heldout_rejected_fraction=QualityThresholds().max_heldout_rejected_fraction,
        max_reprojection_rms_px=math.ceil(p99["reprojection_rms_px"] * 2) / 2,
        max_heldout_mean_mm=math.ceil(p99["heldout_mean_mm"] * 2) / 2,
        max_heldout_max_mm=float(math.ceil(p99["heldout_max_mm"])),
        max_on_table_mean_mm=math.ceil(p99["on_table_mean_mm"] * 2) / 2,
        max_on_table_max_mm=float(math.ceil(p99["on_table_max_mm"])),
        max_on_table_height_error_mm=float(math.ceil(p99["on_table_height_error_mm"])),
    )
    wrong: dict[str, dict[str, object]] = {}
    for name, camera in cameras().items():
        for seed in range(5):
            rng = np.random.default_rng(1000 + seed)
            for setup, (samples, offset) in wrong_setups(camera, rng, args.arm_sigma, seed).items():
                entry = wrong.setdefault(setup, {"refused": 0, "runs": 0, "worst_on_table_mean_mm": 0.0,
                                                 "least_height_error_mm": {}})
                entry["runs"] += 1
                try:
                    fig = figures(samples, camera, rng, args.arm_sigma, seed, tag_offset=offset)
                except CalibrationError:
                    entry["refused"] += 1
                    continue
                entry["refused"] += int(not passes(fig, gates, on_table=name.endswith("_top")))
                worst = max(entry["worst_on_table_mean_mm"], fig["on_table_mean_mm"])
                entry["worst_on_table_mean_mm"] = round(worst, 2)
                least = entry["least_height_error_mm"].get(name, math.inf)
                entry["least_height_error_mm"][name] = round(min(least, fig["on_table_height_error_mm"]), 2)
    defaults = QualityThresholds()
    accepted = sum(passes(fig, defaults, on_table=name.endswith("_top")) for name, fig in all_runs)
    result = {
        "arm_sigma_mm_per_axis": args.arm_sigma,
        "pixel_sigma": 0.3,
        "seeds_per_camera": args.seeds,
        "p99_per_camera": per_camera,
        "proposed_gates": {k: v for k, v in dataclasses.asdict(gates).items() if k != "min_points"},
        "defaults_in_code": dataclasses.asdict(QualityThresholds()),
        "good_fits_accepted_by_defaults": f"{accepted}/{len(all_runs)}",
        "wrong_setups_refused": wrong,
    }
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
