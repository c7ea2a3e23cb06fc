"""Calibration and target figures on the realistic twin over seeds next to the clean twin, both cameras; JSON.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_calibration.py [--seeds 0-9] [--placements 40] [--webcam]
    .venv/bin/python benchmarks/bench_calibration.py --combine seeds_0_4.json seeds_5_9.json   # one summary

``--combine`` summarises the per-seed figures of earlier runs (``--out`` files of the same settings, e.g. a 10-seed
run split over two processes) without running anything; it refuses files whose settings differ.

Every figure of the realistic twin is reported over ``--seeds`` (default 10): the accept rate of the default
gates, mean and worst over the seeds, and the accepted fits that the twin's ground truth says are worse than the
gates (``accepted_but_truth_beyond_gates``: the top camera's cube error against the on-table gates, the front
camera's true map error at the tag heights against the held-out gates). ``--webcam``: the webcam profile.

Per twin: intrinsics of both cameras from rendered ChArUco views through the camera's lens (RMS); the tag
routine (default pose grid 5 x 5 x 4 heights, 25% held out; with the fitted lens on the realistic twin, a 3x4
map with a radial estimate on the clean one) and the on-table check of the top camera. Held-out 3-D error over
every held-out point = |back-project(detected pixel, reported height) - reported tag point|.
Target: the cube at ``--placements`` random spots (random yaw), located with each camera's map, error against
the twin's true cube centre. Reward: at each placement the arm goes to ``--poses`` poses, half uniform in the
reacher's move box, half 15-45 mm from the cube; the success decision from the arm's reported tip and the
located cube (30 mm) is compared with the one from the true tip and the true cube, apart inside and outside the
+-3 mm band around the threshold. Clean twin only: the same at light x0.7 / x1.3 and false detections on scenes
without a cube.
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
from calibration.routine import PoseGrid, QualityThresholds
from calibration.tags import TagDetector
from calibration.target import TargetLocator
from calibration.twin_eval import (
    count_false_detections,
    measure_localisation,
    park_arm,
    random_cube_spot,
    wait_for_fresh_frames,
)
from sim_twin.calibration_twin import calibration_twin
from sim_twin.realism import RealismConfig

MOVE_MIN_MM = np.array([160.0, -110.0, 30.0])  # the twin reacher's move box (config/ros/twin.yaml)
MOVE_MAX_MM = np.array([280.0, 110.0, 140.0])
TARGETS = {"accept_rate": 0.95, "cube_mean_mm": 3.0, "cube_max_mm": 8.0, "reward_outside_band": 1.0,
           "intrinsics_rms_px": 0.5}


def _intrinsics(twin_realism: bool, camera: str, seed: int) -> dict:
    spec = CharucoSpec()
    frames = (_twin_frames(camera, spec, 640, 480, seed, 60, calibration_twin) if twin_realism
              else _clean_frames(camera, spec, seed))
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


BAND_MM = 3.0  # the reward's boundary band: true tip-cube distance within threshold +- this


def _reward_agreement(twin, locators: dict, placements: int, poses: int, seed: int) -> dict:
    """At each cube placement the arm goes to ``poses`` poses: half uniform in the move box, half at a true
    distance of 15-45 mm from the cube (around the 30 mm threshold). The success decision from the reported
    tip and the located cube is compared with the one from the true tip and the true cube, counted apart
    inside the +-3 mm band around the threshold (where the arm's report error alone can flip it) and outside."""
    rng = np.random.default_rng(seed)
    reward = ReachReward()
    counts = {c: {"inside": [0, 0], "outside": [0, 0], "uniform": [0, 0]} for c in locators}
    twin.show_cube()
    for _ in range(placements):
        x, y = random_cube_spot(rng)
        park_arm(twin, y)
        twin.place_cube(x, y, yaw_deg=float(rng.uniform(0, 90)))
        twin.settle(1.0)
        wait_for_fresh_frames(twin)
        located = {}
        for camera, locator in locators.items():
            location = locator.locate(twin.render(camera))
            located[camera] = location.point_mm if location.found else None
        cube = np.asarray(twin.cube_position_mm())
        for i in range(poses):
            if i % 2 == 0:
                target = rng.uniform(MOVE_MIN_MM, MOVE_MAX_MM)
            else:
                direction = rng.normal(0.0, 1.0, 3)
                direction[2] = abs(direction[2]) + 0.6  # from above: the tip stays over the table
                target = cube + rng.uniform(15.0, 45.0) * direction / np.linalg.norm(direction)
                target = np.clip(target, MOVE_MIN_MM, MOVE_MAX_MM)
            if not twin.is_reachable(target):
                continue
            twin.move_to(target)
            true_distance = float(np.linalg.norm(twin.true_position_mm() - cube))
            truth = true_distance < reward.threshold_mm
            kind = "uniform" if i % 2 == 0 else (
                "inside" if abs(true_distance - reward.threshold_mm) <= BAND_MM else "outside")
            for camera, point in located.items():
                decided = point is not None and reward(twin.position_mm(), point).success
                counts[camera][kind][0] += 1
                counts[camera][kind][1] += decided == truth
    return {c: {f"{kind}_poses": n for kind, (n, _) in k.items()} |
            {f"{kind}_agreement": round(a / n, 4) if n else None for kind, (n, a) in k.items()}
            for c, k in counts.items()}


def _truth_errors(twin, camera: str, calibration) -> dict:
    """The fitted map against the twin's ground truth, at the tag heights and at the cube's: the true pixel
    of a point (the twin's own projection through its lens) back-projected through the fit at the point's
    true height, over a grid of the workspace. This is what the gates are meant to bound."""
    rng = np.random.default_rng(11)
    cube_z = twin.table_height_mm + twin.cube_size_mm / 2.0
    out = {}
    for name, heights in (("table", (cube_z,)), ("tag_heights", PoseGrid().heights_mm)):
        errors = []
        for _ in range(120):
            x, y = random_cube_spot(rng)
            z = float(rng.choice(heights))
            pixel = np.array([twin.project_mm(camera, (x, y, z))])
            if not (0 <= pixel[0, 0] < 640 and 0 <= pixel[0, 1] < 480):
                continue
            point = calibration.model.back_project_at_height(pixel, z).reshape(-1)[:2]
            errors.append(float(np.linalg.norm(point - [x, y])))
        out[f"{name}_mean_mm"] = round(float(np.mean(errors)), 3)
        out[f"{name}_max_mm"] = round(float(np.max(errors)), 3)
    return out


def bench_twin(realistic: bool, seed: int, args) -> dict:
    profile = RealismConfig.webcam() if args.webcam else RealismConfig()
    config = sim_twin.TwinConfig(fast_render=args.fast_render, realism=profile if realistic else None)
    twin = sim_twin.UArmTwin(config=config, seed=seed)
    out: dict = {"seed": seed, "intrinsics": {}, "calibration": {}, "cube": {},
                 "latency_ms": {c: round(twin.camera_latency_s(c) * 1000, 1) for c in ("top", "front")}}
    lenses = {}
    label = f"{'realistic' if realistic else 'clean'} seed {seed}"
    for camera in ("top", "front"):
        print(f"{label}: intrinsics {camera}", file=sys.stderr, flush=True)
        fitted = _intrinsics(realistic, camera, seed)
        if realistic:
            lenses[camera] = fitted["lens"]
        out["intrinsics"][camera] = {k: v for k, v in fitted.items() if k != "lens"}
    print(f"{label}: calibration", file=sys.stderr, flush=True)
    run = run_twin_calibration(twin, ["top", "front"], PoseGrid(), sim_twin.TAG_ID, sim_twin.TAG_OFFSET_MM,
                               seed=seed, detector=TagDetector(upsample=2), show_progress=False, lenses=lenses)
    for name, points in run.collection.cameras.items():
        out["calibration"][name] = {"collected_points": len(points.arrays()[0])}
    for name, calibration in run.calibrations.items():
        q = calibration.quality
        out["calibration"][name] |= {
            "accepted": True, "lens": "fitted intrinsics" if name in lenses else "radial estimate",
            "points_used": q.points_used, "outliers_rejected": q.outliers_rejected,
            "reprojection_rms_px": round(q.reprojection_px.rms, 4), "heldout_points": q.heldout_points,
            "heldout_rejected": q.heldout_rejected, "heldout_mean_mm": round(q.heldout_mm.mean, 4),
            "heldout_max_mm": round(q.heldout_mm.max, 4), "truth": _truth_errors(twin, name, calibration),
        }
        if q.on_table_mm is not None:
            out["calibration"][name]["on_table_mean_mm"] = round(q.on_table_mm.mean, 4)
            out["calibration"][name]["on_table_max_mm"] = round(q.on_table_mm.max, 4)
    for name, reason in run.refused.items():
        out["calibration"][name] |= {"accepted": False, "refused": reason}
    locators = {c: TargetLocator.for_cube(cal.model, twin.table_height_mm, twin.cube_size_mm)
                for c, cal in run.calibrations.items()}
    for camera, locator in locators.items():
        print(f"{label}: cube localisation {camera}", file=sys.stderr, flush=True)
        report = measure_localisation(twin, locator, camera, args.placements, seed=seed + 1)
        out["cube"][camera] = {"placements": report.placements, "detected": report.detected,
                               "mean_error_mm": round(report.mean_error_mm, 4),
                               "max_error_mm": round(report.max_error_mm, 4)}
    print(f"{label}: reward agreement", file=sys.stderr, flush=True)
    out["reward"] = _reward_agreement(twin, locators, args.placements, args.poses, seed + 3)
    if not realistic and "top" in locators and args.empty_scenes > 0:
        out["light"] = {}
        for light in (0.7, 1.3):
            twin.set_light_scale(light)
            report = measure_localisation(twin, locators["top"], "top", args.placements // 2, seed=seed + 1)
            false = count_false_detections(twin, locators["top"], "top", args.empty_scenes, seed=seed + 2)
            out["light"][f"x{light}"] = {"detected": f"{report.detected}/{report.placements}",
                                         "mean_error_mm": round(report.mean_error_mm, 4),
                                         "max_error_mm": round(report.max_error_mm, 4), "false_detections": false}
        twin.set_light_scale(1.0)
    twin.close()
    return out


def _stats(values: list[float], worst=max) -> dict:
    values = [v for v in values if v is not None]
    if not values:
        return {}
    return {"mean": round(float(np.mean(values)), 3), "worst": round(float(worst(values)), 3), "n": len(values)}


def summarise(runs: list[dict], gates: QualityThresholds | None = None) -> dict:
    """Over the seeds of one twin, per camera: accept rate, mean and worst of every figure, and the accepted
    fits that the ground truth says are worse than the gates (the top camera's cube error against the on-table
    gates, the front camera's map error at the tag heights against the held-out gates)."""
    gates = gates or QualityThresholds()
    out = {"seeds": [r["seed"] for r in runs]}
    for camera in ("top", "front"):
        cals = [r["calibration"][camera] for r in runs]
        accepted = [c for c in cals if c.get("accepted")]
        cubes = [r["cube"][camera] for r in runs if camera in r["cube"]]
        false_accepts = []
        for r in runs:
            c = r["calibration"][camera]
            if not c.get("accepted"):
                continue
            if camera == "top":
                cube = r["cube"][camera]
                bad = (cube["mean_error_mm"] > gates.max_on_table_mean_mm
                       or cube["max_error_mm"] > gates.max_on_table_max_mm)
            else:
                t = c["truth"]
                bad = (t["tag_heights_mean_mm"] > gates.max_heldout_mean_mm
                       or t["tag_heights_max_mm"] > gates.max_heldout_max_mm)
            if bad:
                false_accepts.append(r["seed"])
        reward = [r["reward"][camera] for r in runs if camera in r["reward"]]

        def pooled(kind: str, reward=reward) -> float | None:
            n = sum(x[f"{kind}_poses"] for x in reward)
            agree = sum(round(x[f"{kind}_agreement"] * x[f"{kind}_poses"]) for x in reward if x[f"{kind}_poses"])
            return round(agree / n, 4) if n else None

        out[camera] = {
            "accepted": f"{len(accepted)}/{len(cals)}",
            "accept_rate": round(len(accepted) / len(cals), 3),
            "refused": {r["seed"]: r["calibration"][camera]["refused"] for r in runs
                        if not r["calibration"][camera].get("accepted")},
            "accepted_but_truth_beyond_gates": false_accepts,
            "collected_points": _stats([c["collected_points"] for c in cals], worst=min),
            "heldout_mean_mm": _stats([c["heldout_mean_mm"] for c in accepted]),
            "heldout_max_mm": _stats([c["heldout_max_mm"] for c in accepted]),
            "on_table_mean_mm": _stats([c.get("on_table_mean_mm") for c in accepted]),
            "on_table_max_mm": _stats([c.get("on_table_max_mm") for c in accepted]),
            "truth_table_mean_mm": _stats([c["truth"]["table_mean_mm"] for c in accepted]),
            "truth_table_max_mm": _stats([c["truth"]["table_max_mm"] for c in accepted]),
            "truth_tag_heights_max_mm": _stats([c["truth"]["tag_heights_max_mm"] for c in accepted]),
            "cube_mean_error_mm": _stats([c["mean_error_mm"] for c in cubes]),
            "cube_max_error_mm": _stats([c["max_error_mm"] for c in cubes]),
            "intrinsics_rms_px": _stats([r["intrinsics"][camera]["rms_px"] for r in runs]),
            "reward_agreement": {k: pooled(k) for k in ("uniform", "outside", "inside")},
            "reward_poses": {k: sum(x[f"{k}_poses"] for x in reward) for k in ("uniform", "outside", "inside")},
        }
    return out


def _verdict(result: dict) -> dict:
    """The issue's targets on the realistic twin over its seeds: the default gates accept >= 95 % of the seeds
    and no fit the truth says is worse than them; the reward agrees everywhere outside the +-3 mm band."""
    real = result.get("realistic", {}).get("summary")
    if real is None:
        return {}
    checks = {
        "accept_rate": all(real[c]["accept_rate"] >= TARGETS["accept_rate"] for c in ("top", "front")),
        "no_false_accept": not any(real[c]["accepted_but_truth_beyond_gates"] for c in ("top", "front")),
        "cube_mean_mm": real["top"]["cube_mean_error_mm"].get("worst", 1e9) <= TARGETS["cube_mean_mm"],
        "cube_max_mm": real["top"]["cube_max_error_mm"].get("worst", 1e9) <= TARGETS["cube_max_mm"],
        "reward_outside_band": (real["top"]["reward_agreement"]["outside"] or 0) >= TARGETS["reward_outside_band"],
        "intrinsics_rms_px": all(real[c]["intrinsics_rms_px"]["worst"] < TARGETS["intrinsics_rms_px"]
                                 for c in ("top", "front")),
    }
    return {"targets": TARGETS, "met": checks}


def _seeds(text: str) -> list[int]:
    if "-" in text:
        low, high = (int(v) for v in text.split("-"))
        return list(range(low, high + 1))
    return [int(v) for v in text.split(",")]


SETTINGS = ("image_size", "fast_render", "profile", "placements", "poses")


def combine(paths: list[str]) -> dict:
    """One result from several --out files of the same settings: their per-seed runs, summarised together."""
    result: dict = {}
    unrecorded: list[str] = []
    runs: dict[str, dict[int, dict]] = {}
    for path in paths:
        with open(path) as f:
            part = json.load(f)
        for key in SETTINGS:  # an older file may not record a setting: said in the result, never guessed
            if key not in part:
                unrecorded.append(f"{path}: {key}")
            elif result.get(key) is not None and part[key] != result[key]:
                raise ValueError(f"{path} was run with {key}={part[key]!r}, an earlier file with {result[key]!r}")
            else:
                result[key] = part[key]
        for kind in ("clean", "realistic"):
            for run in part.get(kind, {}).get("per_seed", []):
                if run["seed"] in runs.setdefault(kind, {}):
                    raise ValueError(f"{path}: {kind} seed {run['seed']} is in two of the files")
                runs[kind][run["seed"]] = run
    for kind, by_seed in runs.items():
        ordered = [by_seed[seed] for seed in sorted(by_seed)]
        result[kind] = {"summary": summarise(ordered), "per_seed": ordered}
    result.update(_verdict(result))
    result["combined_from"] = list(paths)
    if unrecorded:
        result["settings_not_recorded"] = unrecorded
    return result


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--placements", type=int, default=40, help="cube placements per twin and seed")
    parser.add_argument("--poses", type=int, default=10, help="arm poses per placement for the reward check")
    parser.add_argument("--empty-scenes", type=int, default=50, help="scenes without a cube per light level")
    parser.add_argument("--twins", default="clean,realistic", help="which twins: clean, realistic or both")
    parser.add_argument("--seeds", type=_seeds, default=list(range(10)),
                        help="realistic twin seeds: 0-9 or 0,3,5 (the clean twin: the first)")
    parser.add_argument("--out", help="also write the JSON here, updated after every seed")
    parser.add_argument("--fast-render", action="store_true", help="the twin's cheaper renderer")
    parser.add_argument("--webcam", action="store_true", help="the realistic twin's webcam profile "
                        "(RealismConfig.webcam: blur, demosaicing, shot noise, vignetting, auto-exposure, flicker, "
                        "JPEG)")
    parser.add_argument("--combine", nargs="+", metavar="JSON",
                        help="summarise the per-seed figures of these --out files instead of running")
    args = parser.parse_args(argv)
    if args.combine:
        try:
            result = combine(args.combine)
        except (OSError, ValueError, KeyError) as exc:
            parser.error(f"--combine: {exc}")
        print(json.dumps(result, indent=2))
        return 0 if all(result.get("met", {}).values()) else 1
    start = time.perf_counter()
    result: dict = {"image_size": [640, 480], "fast_render": args.fast_render,
                    "profile": "webcam" if args.webcam else "basic", "placements": args.placements, "poses": args.poses}
    for kind in (k.strip() for k in args.twins.split(",")):
        if kind not in ("clean", "realistic"):
            parser.error(f"--twins takes clean and/or realistic, got {kind!r}")
        seeds = args.seeds if kind == "realistic" else args.seeds[:1]
        runs = []
        for seed in seeds:
            runs.append(bench_twin(kind == "realistic", seed, args))
            result[kind] = {"summary": summarise(runs), "per_seed": runs}
            if args.out:
                with open(args.out, "w") as f:
                    json.dump(result, f, indent=2)
    result.update(_verdict(result))
    result["seconds"] = round(time.perf_counter() - start, 1)
    print(json.dumps(result, indent=2))
    return 0 if all(result.get("met", {}).values()) else 1


if __name__ == "__main__":
    raise SystemExit(main())
