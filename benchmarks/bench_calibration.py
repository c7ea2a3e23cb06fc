"""Calibration and target figures on the realistic twin next to the clean twin, both cameras; one JSON object.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_calibration.py [--placements 100] [--twins clean,realistic]

Per twin: intrinsics of both cameras from rendered ChArUco views through the camera's lens (RMS); the tag
routine (default pose grid 5 x 5 x 4 heights, 25% held out; with the fitted lens on the realistic twin, a 3x4
map with a radial estimate on the clean one) and the on-table check of the top camera. Held-out 3-D error over
every held-out point = |back-project(detected pixel, reported height) - reported tag point|.
Target: the cube at ``--placements`` random spots (random yaw), located with each camera's map, error against
the twin's true cube centre. Reward: at each placement the arm goes to ``--poses`` random poses in the
reacher's move box; the success decision from the arm's reported tip and the located cube (30 mm) is
compared with the one from the true tip and the true cube. Clean twin only: the same at light x0.7 / x1.3
and false detections on scenes without a cube.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

import sim_twin
from calibration.cli import run_twin_calibration
from calibration.intrinsics import BoardDetector, CharucoSpec, fit_intrinsics
from calibration.intrinsics_cli import _twin_frames, collect_views
from calibration.reward import ReachReward
from calibration.routine import PoseGrid
from calibration.tags import TagDetector
from calibration.target import TargetLocator
from calibration.twin_eval import count_false_detections, measure_localisation, park_arm, random_cube_spot
from sim_twin.realism import RealismConfig

MOVE_MIN_MM = np.array([160.0, -110.0, 30.0])  # the twin reacher's move box (config/ros/twin.yaml)
MOVE_MAX_MM = np.array([280.0, 110.0, 140.0])
TARGETS = {"heldout_mean_mm": 2.0, "heldout_max_mm": 5.0, "cube_mean_mm": 3.0, "cube_max_mm": 8.0,
           "reward_agreement": 0.99, "intrinsics_rms_px": 0.5}


def _intrinsics(twin_realism: bool, camera: str, seed: int) -> dict:
    spec = CharucoSpec()
    frames = _twin_frames(camera, spec, 640, 480, seed, 60) if twin_realism else _clean_frames(camera, spec, seed)
    views, coverage = collect_views(frames, BoardDetector(spec), (640, 480), 20, log=lambda _m: None)
    result = fit_intrinsics(views, (640, 480), camera, spec)
    return {"rms_px": round(result.rms_px, 4), "views": result.views_used, "coverage": coverage.render(),
            "lens": result.lens, "dist_coeffs": [round(float(v), 4) for v in result.lens.dist_coeffs[:2]]}


def _clean_frames(camera: str, spec: CharucoSpec, seed: int):
    from calibration.simulated import random_board_poses, render_board_view
    from sim_twin.projection import intrinsic_matrix

    twin = sim_twin.UArmTwin(sim_twin.TwinConfig(fast_render=True), seed=seed)
    k = intrinsic_matrix(twin.model, camera, 640, 480)
    rng = np.random.default_rng(seed)
    board = spec.image(3.0)
    distance = (1.6 * spec.size_mm[0] * k[0, 0] / 640, 2.6 * spec.size_mm[0] * k[0, 0] / 640)
    for rvec, tvec in random_board_poses(rng, 60, spec.size_mm, distance, k):
        yield render_board_view(board, 3.0, k, np.zeros(5), rvec, tvec, rng=rng)


def _reward_agreement(twin, locators: dict, placements: int, poses: int, seed: int) -> dict:
    rng = np.random.default_rng(seed)
    reward = ReachReward()
    agree = {c: 0 for c in locators}
    total, near_total, near_agree = 0, 0, {c: 0 for c in locators}
    twin.show_cube()
    for _ in range(placements):
        x, y = random_cube_spot(rng)
        park_arm(twin, y)
        twin.place_cube(x, y, yaw_deg=float(rng.uniform(0, 90)))
        twin.settle(1.0)
        located = {}
        for camera, locator in locators.items():
            location = locator.locate(twin.render(camera))
            located[camera] = location.point_mm if location.found else None
        cube = np.asarray(twin.cube_position_mm())
        for i in range(poses):
            # Half the poses uniform in the move box, half within 45 mm of the cube (the decision boundary).
            if i % 2 == 0:
                target = rng.uniform(MOVE_MIN_MM, MOVE_MAX_MM)
            else:
                target = cube + rng.normal(0, 1, 3) * np.array([25.0, 25.0, 0.0]) + [0, 0, rng.uniform(18, 45)]
                target = np.clip(target, MOVE_MIN_MM, MOVE_MAX_MM)
            if not twin.is_reachable(target):
                continue
            twin.move_to(target)
            truth = reward(twin.true_position_mm(), cube).success
            total += i % 2 == 0
            near_total += i % 2 == 1
            for camera, point in located.items():
                decided = point is not None and reward(twin.position_mm(), point).success
                if i % 2 == 0:
                    agree[camera] += decided == truth
                else:
                    near_agree[camera] += decided == truth
    return {c: {"uniform_poses": total, "agreement": round(agree[c] / max(total, 1), 4),
                "near_cube_poses": near_total, "near_cube_agreement": round(near_agree[c] / max(near_total, 1), 4)}
            for c in locators}


def bench_twin(realistic: bool, args) -> dict:
    config = sim_twin.TwinConfig(fast_render=args.fast_render, realism=RealismConfig() if realistic else None)
    twin = sim_twin.UArmTwin(config=config, seed=args.seed)
    out: dict = {"intrinsics": {}, "calibration": {}, "cube": {}}
    lenses = {}
    for camera in ("top", "front"):
        print(f"{'realistic' if realistic else 'clean'}: intrinsics {camera}", file=sys.stderr, flush=True)
        fitted = _intrinsics(realistic, camera, args.seed)
        if realistic:
            lenses[camera] = fitted["lens"]
        out["intrinsics"][camera] = {k: v for k, v in fitted.items() if k != "lens"}
    print("calibration", file=sys.stderr, flush=True)
    run = run_twin_calibration(twin, ["top", "front"], PoseGrid(), sim_twin.TAG_ID, sim_twin.TAG_OFFSET_MM,
                               seed=args.seed, detector=TagDetector(upsample=2), show_progress=False, lenses=lenses)
    for name, calibration in run.calibrations.items():
        q = calibration.quality
        out["calibration"][name] = {
            "accepted": True, "lens": "fitted intrinsics" if name in lenses else "radial estimate",
            "points_used": q.points_used, "outliers_rejected": q.outliers_rejected,
            "reprojection_rms_px": round(q.reprojection_px.rms, 4), "heldout_points": q.heldout_points,
            "heldout_rejected": q.heldout_rejected, "heldout_mean_mm": round(q.heldout_mm.mean, 4),
            "heldout_max_mm": round(q.heldout_mm.max, 4),
        }
        if q.on_table_mm is not None:
            out["calibration"][name]["on_table_mean_mm"] = round(q.on_table_mm.mean, 4)
            out["calibration"][name]["on_table_max_mm"] = round(q.on_table_mm.max, 4)
    for name, reason in run.refused.items():
        out["calibration"][name] = {"accepted": False, "refused": reason}
    locators = {c: TargetLocator.for_cube(cal.model, twin.table_height_mm, twin.cube_size_mm)
                for c, cal in run.calibrations.items()}
    for camera, locator in locators.items():
        print(f"cube localisation {camera}", file=sys.stderr, flush=True)
        report = measure_localisation(twin, locator, camera, args.placements, seed=args.seed + 1)
        out["cube"][camera] = {"placements": report.placements, "detected": report.detected,
                               "mean_error_mm": round(report.mean_error_mm, 4),
                               "max_error_mm": round(report.max_error_mm, 4)}
    print("reward agreement", file=sys.stderr, flush=True)
    out["reward"] = _reward_agreement(twin, locators, args.placements, args.poses, args.seed + 3)
    if not realistic and "top" in locators:
        out["light"] = {}
        for light in (0.7, 1.3):
            twin.set_light_scale(light)
            report = measure_localisation(twin, locators["top"], "top", args.placements // 2, seed=args.seed + 1)
            false = count_false_detections(twin, locators["top"], "top", args.empty_scenes, seed=args.seed + 2)
            out["light"][f"x{light}"] = {"detected": f"{report.detected}/{report.placements}",
                                         "mean_error_mm": round(report.mean_error_mm, 4),
                                         "max_error_mm": round(report.max_error_mm, 4), "false_detections": false}
        twin.set_light_scale(1.0)
    return out


def _verdict(result: dict) -> dict:
    """The issue's targets on the realistic twin (the cube and reward on the top camera, which finds the cube)."""
    real = result.get("realistic")
    if real is None:
        return {}
    cal = real["calibration"]
    checks = {
        "calibration_accepted": all(c.get("accepted") for c in cal.values()),
        "heldout_mean_mm": all(c.get("heldout_mean_mm", 1e9) <= TARGETS["heldout_mean_mm"] for c in cal.values()),
        "heldout_max_mm": all(c.get("heldout_max_mm", 1e9) <= TARGETS["heldout_max_mm"] for c in cal.values()),
        "cube_mean_mm": real["cube"].get("top", {}).get("mean_error_mm", 1e9) <= TARGETS["cube_mean_mm"],
        "cube_max_mm": real["cube"].get("top", {}).get("max_error_mm", 1e9) <= TARGETS["cube_max_mm"],
        "reward_agreement": real["reward"].get("top", {}).get("agreement", 0) >= TARGETS["reward_agreement"],
        "intrinsics_rms_px": all(i["rms_px"] < TARGETS["intrinsics_rms_px"] for i in real["intrinsics"].values()),
    }
    return {"targets": TARGETS, "met": checks}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--placements", type=int, default=100, help="cube placements per twin")
    parser.add_argument("--poses", type=int, default=10, help="arm poses per placement for the reward check")
    parser.add_argument("--empty-scenes", type=int, default=50, help="scenes without a cube per light level")
    parser.add_argument("--twins", default="clean,realistic", help="which twins: clean, realistic or both")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--fast-render", action="store_true", help="the twin's cheaper renderer")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    result: dict = {"image_size": [640, 480], "fast_render": args.fast_render}
    for kind in (k.strip() for k in args.twins.split(",")):
        if kind not in ("clean", "realistic"):
            parser.error(f"--twins takes clean and/or realistic, got {kind!r}")
        result[kind] = bench_twin(kind == "realistic", args)
    result.update(_verdict(result))
    result["seconds"] = round(time.perf_counter() - start, 1)
    print(json.dumps(result, indent=2))
    return 0 if all(result.get("met", {}).values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
