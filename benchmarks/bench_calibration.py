"""Measure the calibration and target targets of issue 5 on the twin; print one JSON object.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_calibration.py [--placements 100] [--fast-render]

Calibration: the routine with the default pose grid (5 x 5 x 4 heights), 25% of the tag positions held out;
held-out 3-D error = |back-project(detected pixel, true height) - true tag point|.
Target: the top camera's fitted map, the cube at random spots (random yaw), error against the twin's cube
centre; false detections on scenes without a cube with the arm at random poses; the same at light x0.7/x1.3.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import sim_twin
from calibration.cli import run_twin_calibration
from calibration.routine import PoseGrid
from calibration.tags import TagDetector
from calibration.target import TargetLocator
from calibration.twin_eval import count_false_detections, measure_localisation


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--placements", type=int, default=100, help="cube placements per light level")
    parser.add_argument("--empty-scenes", type=int, default=100, help="scenes without a cube per light level")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fast-render", action="store_true", help="the twin's cheaper renderer")
    args = parser.parse_args(argv)

    start = time.perf_counter()
    twin = sim_twin.UArmTwin(config=sim_twin.TwinConfig(fast_render=args.fast_render), seed=args.seed)
    run = run_twin_calibration(
        twin,
        ["top", "front"],
        PoseGrid(),
        sim_twin.TAG_ID,
        sim_twin.TAG_OFFSET_MM,
        seed=args.seed,
        detector=TagDetector(upsample=2),
    )
    result: dict = {"image_size": [640, 480], "fast_render": args.fast_render, "calibration": {}}
    for name, calibration in run.calibrations.items():
        q = calibration.quality
        result["calibration"][name] = {
            "points_used": q.points_used,
            "outliers_rejected": q.outliers_rejected,
            "reprojection_rms_px": round(q.reprojection_px.rms, 4),
            "heldout_points": q.heldout_points,
            "heldout_mean_mm": round(q.heldout_mm.mean, 4),
            "heldout_max_mm": round(q.heldout_mm.max, 4),
        }
    for name, reason in run.refused.items():
        result["calibration"][name] = {"refused": reason}
    if "top" not in run.calibrations:
        print(json.dumps(result, indent=2))
        return 1

    locator = TargetLocator.for_cube(run.calibrations["top"].model, twin.table_height_mm, twin.cube_size_mm)
    result["target"] = {}
    for light in (1.0, 0.7, 1.3):
        print(f"target at light x{light}", file=sys.stderr, flush=True)
        twin.set_light_scale(light)
        report = measure_localisation(twin, locator, "top", args.placements, seed=args.seed + 1)
        false = count_false_detections(twin, locator, "top", args.empty_scenes, seed=args.seed + 2)
        result["target"][f"light_x{light}"] = {
            "placements": report.placements,
            "detected": report.detected,
            "mean_error_mm": round(report.mean_error_mm, 4),
            "max_error_mm": round(report.max_error_mm, 4),
            "empty_scenes": args.empty_scenes,
            "false_detections": false,
        }
    twin.set_light_scale(1.0)
    result["seconds"] = round(time.perf_counter() - start, 1)
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
