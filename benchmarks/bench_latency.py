"""Camera latency measured as ``sslrl doctor --latency --twin`` does, against the realistic twin's true latency.

    MUJOCO_GL=egl .venv/bin/python benchmarks/bench_latency.py [--seeds 0,1,2,3,4] [--strokes 10] [--fps 30]

Per seed: a realistic twin (its own lens, noise, blur, 50-130 ms latency with +-10 ms jitter, arm report
error and backlash), the tag stroked back and forth around the doctor's centre, both cameras at 640x480.
The true latency is the twin's delay from the middle of a frame's exposure to its delivery (what the camera
node's ``latency_s`` subtracts). Target: every estimate within 15 ms of it. Prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from sim_twin import TAG_ID, TwinConfig, UArmTwin
from sim_twin.realism import RealismConfig
from sslrl.bringup.latency import record_twin, stroke_targets

TARGET_ERROR_MS = 15.0


def measure_seed(seed: int, strokes: int, fps: float, fast_render: bool) -> dict:
    twin = UArmTwin(TwinConfig(fast_render=fast_render, realism=RealismConfig()), seed=seed)
    try:
        t0 = time.perf_counter()
        recording = record_twin(twin, twin.camera_names, TAG_ID, stroke_targets(strokes=strokes), fps=fps)
        out = {"seed": seed, "wall_s": round(time.perf_counter() - t0, 1)}
        for camera in twin.camera_names:
            estimate = recording.estimate(camera)
            truth_ms = twin.camera_latency_s(camera) * 1000.0
            found = np.isfinite(np.array(recording.frame_uv[camera])[:, 0])
            out[camera] = {"true_ms": round(truth_ms, 2), "estimated_ms": round(estimate.latency_s * 1000.0, 2),
                           "error_ms": round(estimate.latency_s * 1000.0 - truth_ms, 2),
                           "uncertainty_ms": round(estimate.uncertainty_s * 1000.0, 2),
                           "residual_px": round(estimate.residual_px, 3), "frames_used": estimate.frames,
                           "frames_with_tag": int(found.sum()), "frames": int(len(found))}
        return out
    finally:
        twin.close()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated twin seeds")
    parser.add_argument("--strokes", type=int, default=10, help="back-and-forth strokes of the tag")
    parser.add_argument("--fps", type=float, default=30.0, help="frames per second of each camera")
    parser.add_argument("--full-render", action="store_true", help="the twin's full renderer (slower)")
    args = parser.parse_args(argv)
    runs = [measure_seed(int(s), args.strokes, args.fps, not args.full_render) for s in args.seeds.split(",")]
    errors = [abs(r[c]["error_ms"]) for r in runs for c in ("top", "front")]
    print(json.dumps({"runs": runs, "max_abs_error_ms": max(errors), "mean_abs_error_ms": round(np.mean(errors), 2),
                      "target_ms": TARGET_ERROR_MS, "within_target": bool(max(errors) <= TARGET_ERROR_MS)},
                     indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
