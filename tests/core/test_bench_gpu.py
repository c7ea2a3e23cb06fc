"""benchmarks/bench_gpu.py runs on a CPU host with tiny settings and prints the JSON it promises."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "benchmarks" / "bench_gpu.py"
TINY = ["--device", "cpu", "--agents", "sac-aug-100", "curl", "--batches", "2", "--updates", "1", "--warmup", "1",
        "--env-steps", "2", "--fill", "20"]


def _run(args, timeout=300):
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True, timeout=timeout,
                          env=env, cwd=ROOT)


@pytest.mark.slow
def test_cpu_run_prints_every_figure(tmp_path):
    out = tmp_path / "gpu.json"
    proc = _run([*TINY, "--out", str(out)])
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout)
    assert json.loads(out.read_text()) == result
    assert {"info", "settings", "update", "env", "checks", "projected_100k_run", "errors", "wall_s"} <= set(result)
    assert result["errors"] == [] and result["info"]["device"] == "cpu"
    assert result["checks"] == {"DeviceFrameReplay_equals_host": True, "PinnedFrameReplay_equals_host": True,
                                "prefetch_equals_host": True, "ok": True}
    for name in ("sac-aug-100", "curl"):
        entry = result["update"][name]["2"]
        assert {"median_ms", "p90_ms", "pipelined_ms", "act_ms", "h2d_bytes_per_update", "batch_bytes",
                "replay"} <= set(entry)
        assert entry["finite"] and 0 < entry["median_ms"] <= entry["p90_ms"]
        assert result["projected_100k_run"][name]["minutes"] > 0
    env = result["env"]
    assert env["steps_per_s"] > 0 and env["action_repeat"] == 4 and env["MUJOCO_GL"] == "egl"
    assert result["projected_100k_run"]["agent_steps"] == 25_000


def test_a_measurement_over_the_budget_is_skipped_and_the_json_still_printed():
    proc = _run([*TINY[:3], "sac-aug-100", *TINY[5:], "--budget", "1"])
    assert proc.returncode == 0, proc.stderr[-3000:]
    result = json.loads(proc.stdout)
    assert "skipped" in result["update"]["sac-aug-100"]["2"]["error"]
    assert "error" in result["projected_100k_run"] or "sac-aug-100" not in result["projected_100k_run"]


@pytest.mark.slow
def test_bad_options_fail_with_one_clear_line():
    proc = _run(["--device", "cpu", "--agents", "no-such-agent"], timeout=120)
    assert proc.returncode == 2 and "unknown preset(s) no-such-agent" in proc.stderr
    if not torch.cuda.is_available():
        proc = _run(["--device", "cuda"], timeout=120)
        assert proc.returncode == 2 and "sees no CUDA device" in proc.stderr and len(proc.stderr.splitlines()) == 1


def test_the_paper_robot_projection_prices_every_agent_of_the_suite():
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        import bench_gpu
    finally:
        sys.path.remove(str(ROOT / "benchmarks"))
    from sslrl.experiments.suites import load_suite

    assert list(bench_gpu.ROBOT_FIGURE) == load_suite("paper-robot").agents
    # The suite header's figures: 2 ms per twin step, 1 ms per act, 10 ms per update (30 ms for CURL and ELo).
    update = {name: {"512": {"pipelined_ms": 30.0 if name in ("curl", "elo-sac-v3") else 10.0, "act_ms": 1.0}}
              for name in bench_gpu.AGENTS}
    projection = bench_gpu.robot_projection({"twin_env": {"step_ms": 2.0}, "update": update})
    assert projection["sac-aug-100"]["hours_per_seed"] == pytest.approx(100_000 * 13e-3 / 3600, abs=1e-3)
    assert projection["elo-sac"]["priced_as"] == "elo-sac-v3" and projection["elo-sac"]["gpu_hours"] == pytest.approx(
        10 * 100_000 * 33e-3 / 3600, abs=0.01)
    assert projection["gpu_hours_total"] == pytest.approx(29.2, abs=0.1)  # the suite header says ~29
    assert "error" in bench_gpu.robot_projection({"update": update})
