"""``sslrl calibrate --twin``: run the calibration routine against the MuJoCo twin, without ROS.

``--realism`` calibrates the realistic twin; intrinsics saved in ``--out`` (``sslrl calibrate intrinsics
--twin``) give the lens model; every quality gate is an option (``--max-heldout-mean-mm`` ...).

The ``sslrl`` console script forwards its arguments to ``calibrate_twin_main`` with a ``TwinFactory``
(``sim_twin.calibration_twin``): ``calibration`` imports nothing of the project's, the twin included.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from calibration.camera_model import LensDistortion
from calibration.errors import CalibrationError, CalibrationFileError
from calibration.interfaces import TwinCamera, TwinFactory
from calibration.intrinsics import intrinsics_path, load_intrinsics
from calibration.routine import (
    PoseGrid,
    QualityThresholds,
    TagCollection,
    TopUp,
    collect_tag_samples,
    fit_camera_calibration,
    format_quality_report,
    gate_on_table,
    measure_on_table_points,
    on_table_height_error_mm,
)
from calibration.storage import CameraCalibration, save_calibration
from calibration.tags import TagDetector
from calibration.target import TargetLocator
from calibration.twin_eval import TwinCubePlacer, wait_for_fresh_frames
from calibration.twin_eval import on_table_spots as on_table_spots_for


@dataclass
class TwinCalibrationRun:
    """Everything one run produced: accepted calibrations, refusals with their reasons, the raw samples."""

    calibrations: dict[str, CameraCalibration] = field(default_factory=dict)
    refused: dict[str, str] = field(default_factory=dict)
    collection: TagCollection | None = None


def run_twin_calibration(
    twin: Any,
    cameras: Sequence[str],
    grid: PoseGrid,
    tag_id: int,
    tag_offset_mm: Sequence[float],
    width: int = 640,
    height: int = 480,
    seed: int = 0,
    heldout_fraction: float = 0.25,
    thresholds: QualityThresholds | None = None,
    show_progress: bool = True,
    detector: TagDetector | None = None,
    on_table_camera: str | None = "top",
    on_table_spots: int = 8,
    lenses: dict[str, LensDistortion] | None = None,
    settle_s: float = 0.3,
    top_up_poses: int = 48,
) -> TwinCalibrationRun:
    """Collect tag samples with the twin's arm and cameras, then fit and check each camera.

    The camera that finds the cube (``on_table_camera``) is also checked on the table: the cube is placed
    at ``on_table_spots`` spots and located through the new map. ``lenses`` gives known intrinsics per camera.
    ``top_up_poses``: at most this many extra poses for a camera short of the gate's ``min_points`` (``TopUp``).
    """
    sources = {name: TwinCamera(twin, name, width, height) for name in cameras}

    def progress(index: int, total: int) -> None:
        if show_progress and (index % 10 == 0 or index == total - 1):
            print(f"calibration pose {index + 1}/{total}", file=sys.stderr, flush=True)

    # Wait (simulated time) for the arm to stop ringing, then for frames exposed after that.
    def settle() -> None:
        twin.run_for(settle_s)
        wait_for_fresh_frames(twin)

    gates = thresholds or QualityThresholds()
    collection = collect_tag_samples(
        twin, sources, grid.poses(seed), tag_id, tag_offset_mm, detector=detector, progress=progress,
        settle=settle if settle_s > 0 else None, top_up=TopUp(min_points=gates.min_points, max_poses=top_up_poses),
        seed=seed,
    )
    run = TwinCalibrationRun(collection=collection)
    for name in cameras:
        try:
            run.calibrations[name] = fit_camera_calibration(
                collection.cameras[name],
                tag_id,
                tag_offset_mm,
                gates,
                heldout_fraction,
                lens=(lenses or {}).get(name),
                seed=seed,
                source=f"twin seed={seed} grid={grid.n_stretch}x{grid.n_angle} z={list(grid.heights_mm)}",
            )
            if name == on_table_camera and on_table_spots > 0:
                calibration = run.calibrations.pop(name)
                locator = TargetLocator.for_cube(calibration.model, twin.table_height_mm, twin.cube_size_mm)
                believed, located = measure_on_table_points(
                    TwinCubePlacer(twin), sources[name], locator, on_table_spots_for(on_table_spots, seed + 7)
                )
                errors = np.linalg.norm(located - believed, axis=1)
                errors = np.where(np.isfinite(errors), errors, np.inf)
                height = (on_table_height_error_mm(calibration.model, believed, located)
                          if np.isfinite(errors).all() else None)
                run.calibrations[name] = gate_on_table(calibration, errors, gates, height)
        except CalibrationError as exc:
            run.refused[name] = str(exc)
    return run


def _parse_grid(text: str) -> tuple[int, int]:
    try:
        n_stretch, n_angle = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"--grid wants STRETCHxANGLE counts such as 5x5, got {text!r}"
        ) from exc
    if n_stretch < 1 or n_angle < 1:
        raise argparse.ArgumentTypeError("--grid counts must be >= 1")
    return n_stretch, n_angle


def _parse_floats(text: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected comma-separated numbers, got {text!r}") from exc
    if not values:
        raise argparse.ArgumentTypeError("expected at least one number")
    return values


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sslrl calibrate --twin", description="Calibrate the twin's cameras with the AprilTag routine."
    )
    parser.add_argument("--cameras", default="top,front", help="comma-separated camera names")
    parser.add_argument(
        "--out", type=Path, default=Path("config/calibration"), help="folder for <prefix>_<camera>.yaml"
    )
    parser.add_argument("--prefix", default="twin", help="file name prefix")
    parser.add_argument(
        "--heights",
        type=_parse_floats,
        default=PoseGrid().heights_mm,
        help="tool heights in mm, comma-separated",
    )
    parser.add_argument(
        "--grid",
        type=_parse_grid,
        default=(PoseGrid().n_stretch, PoseGrid().n_angle),
        help="poses per height as STRETCHxANGLE, e.g. 5x5",
    )
    parser.add_argument(
        "--stretch",
        type=_parse_floats,
        default=PoseGrid().stretch_mm,
        help="min,max distance from the base axis in mm",
    )
    parser.add_argument(
        "--angle", type=_parse_floats, default=PoseGrid().angle_deg, help="min,max base angle in degrees"
    )
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--heldout-fraction", type=float, default=0.25)
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument(
        "--tag-upsample",
        type=int,
        default=2,
        help="enlarge frames before tag detection (finds more of the oblique camera's tags)",
    )
    parser.add_argument(
        "--fast-render", action="store_true", help="the twin's cheaper renderer (about 3x faster)"
    )
    parser.add_argument("--realism", action="store_true",
                        help="the realistic twin (lens distortion, noise, latency, blur, arm report error)")
    parser.add_argument("--webcam", action="store_true",
                        help="with --realism: the webcam profile (blur, demosaicing, shot noise, vignetting, "
                             "auto-exposure, flicker, JPEG)")
    parser.add_argument("--no-intrinsics", action="store_true",
                        help="ignore <prefix>_<camera>_intrinsics.yaml in --out (fit a 3x4 map with a radial "
                             "estimate instead of the lens model)")
    parser.add_argument("--top-up-poses", type=int, default=48,
                        help="at most this many extra poses, near where it saw the tag, for a camera with fewer "
                             "points than --min-points (0: none)")
    parser.add_argument("--on-table-spots", type=int, default=8,
                        help="cube spots of the on-table check of the top camera (0: skip it)")
    for f in dataclasses.fields(QualityThresholds):
        parser.add_argument(f"--{f.name.replace('_', '-')}", dest=f"gate_{f.name}", type=type(f.default),
                            default=f.default, help=f"quality gate (default {f.default})")
    parser.add_argument("--dry-run", action="store_true", help="print the report, write nothing")
    return parser


def calibrate_twin_main(argv: list[str] | None, make_twin: TwinFactory) -> int:
    """Run the routine against a fresh twin from ``make_twin``; 0 when every camera was calibrated and saved,
    else 1."""
    args = build_parser().parse_args(argv)
    if args.tag_upsample < 1:
        print("--tag-upsample must be >= 1", file=sys.stderr)
        return 2
    if args.top_up_poses < 0:
        print(f"--top-up-poses must be >= 0, got {args.top_up_poses}", file=sys.stderr)
        return 2
    if len(args.stretch) != 2 or len(args.angle) != 2:
        print("--stretch and --angle take two numbers: min,max", file=sys.stderr)
        return 2
    cameras = [c.strip() for c in args.cameras.split(",") if c.strip()]
    twin, tag_id, tag_offset_mm = make_twin(args.fast_render, args.realism, args.seed, webcam=args.webcam)
    unknown = [c for c in cameras if c not in twin.camera_names]
    if unknown:
        print(f"the twin has no camera(s) {unknown}; it has {list(twin.camera_names)}", file=sys.stderr)
        return 2
    try:
        thresholds = QualityThresholds(**{f.name: getattr(args, f"gate_{f.name}")
                                          for f in dataclasses.fields(QualityThresholds)})
    except ValueError as exc:
        print(str(exc), file=sys.stderr)
        return 2
    lenses = {}
    for name in cameras:
        path = intrinsics_path(args.out, args.prefix, name)
        if path.exists() and not args.no_intrinsics:
            try:
                lenses[name] = load_intrinsics(path, camera=name, image_size=(args.width, args.height)).lens
            except CalibrationFileError as exc:
                print(str(exc), file=sys.stderr)
                return 2
            print(f"camera {name}: lens model from {path}")
    grid = PoseGrid(
        stretch_mm=tuple(args.stretch),
        angle_deg=tuple(args.angle),
        heights_mm=tuple(args.heights),
        n_stretch=args.grid[0],
        n_angle=args.grid[1],
    )
    run = run_twin_calibration(
        twin,
        cameras,
        grid,
        tag_id,
        np.asarray(tag_offset_mm, float),
        args.width,
        args.height,
        args.seed,
        args.heldout_fraction,
        thresholds=thresholds,
        detector=TagDetector(upsample=args.tag_upsample),
        on_table_spots=args.on_table_spots,
        lenses=lenses,
        top_up_poses=args.top_up_poses,
    )
    collection = run.collection
    assert collection is not None
    extra = collection.top_up_poses
    topped = f" ({extra} of them extra, for cameras short of points)" if extra else ""
    print(
        f"visited {collection.visited_poses} poses{topped}, {len(collection.unreachable_poses)} unreachable skipped"
    )
    for name in cameras:
        if name in run.calibrations:
            calibration = run.calibrations[name]
            print(format_quality_report(calibration))
            if not args.dry_run:
                print(f"  saved {save_calibration(calibration, args.out / f'{args.prefix}_{name}.yaml')}")
        else:
            print(f"camera {name}: calibration refused: {run.refused[name]}")
            if not args.dry_run:
                samples_path = args.out / f"{args.prefix}_{name}_samples.npz"
                samples_path.parent.mkdir(parents=True, exist_ok=True)
                points, pixels = collection.cameras[name].arrays()
                np.savez(samples_path, points_mm=points, pixels=pixels)
                print(f"  kept the {len(points)} collected samples in {samples_path}")
    return 0 if not run.refused else 1

