"""Grids of tiny real training runs: the local pool, a kill midway and its resume, a local Ray instance giving
the same returns, retries and clear errors."""

from __future__ import annotations

import json
import os
import signal
import subprocess

import pytest

from sslrl.experiments.backends import InlineBackend, LocalBackend
from sslrl.experiments.grid import plan_grid, run_grid, write_manifest
from sslrl.experiments.report import write_report
from sslrl.experiments.runs import read_result, run_dir
from sslrl.experiments.suites import Suite, load_suite
from sslrl_core.config import ConfigError
from tests.experiments.helpers import ENV, TINY_AGENTS, TINY_SUITE, cli, wait_for, write_suite


def _returns(out) -> dict[str, list[float]]:
    return {agent: read_result(run_dir(out, agent, ENV, 0))["returns"] for agent in TINY_AGENTS}


@pytest.fixture(scope="module")
def tiny_suite(tmp_path_factory):
    return write_suite(tmp_path_factory.mktemp("suite") / "tiny.yaml")


@pytest.fixture(scope="module")
def local_grid(tiny_suite, tmp_path_factory):
    """The uninterrupted reference grid: drq and curl, one seed, on the spawn process pool."""
    out = tmp_path_factory.mktemp("local")
    suite = load_suite(str(tiny_suite))
    specs = plan_grid(suite, TINY_AGENTS, [0], out)
    write_manifest(out, suite, specs)
    with LocalBackend(workers=2) as backend:
        report = run_grid(specs, backend, progress=False, summary_dir=out)
    assert not report.failed and len(report.finished) == 2
    return out


@pytest.mark.slow
def test_runs_have_config_metrics_and_final_returns(local_grid):
    for agent in TINY_AGENTS:
        path = run_dir(local_grid, agent, ENV, 0)
        result = read_result(path)
        assert result["env_steps"] == 400 and result["step"] == 400 and len(result["returns"]) == 1
        assert result["score"] == result["returns"][0] and result["resumed"] is False
        assert [json.loads(line)["step"] for line in (path / "eval.jsonl").read_text().splitlines()] == [200, 400]
        assert (path / "config.yaml").is_file() and (path / "checkpoint.pt").is_file()
        assert not (path / "replay.npz").exists()  # dropped once the run finished
    assert "2 runs: 0 already done, 2 finished now" in (local_grid / "summary.json").read_text()
    paths = write_report(local_grid, plots=True)
    assert "| drq |" in paths["markdown"].read_text() and paths["curves"].stat().st_size > 0


@pytest.mark.slow
def test_grid_killed_midway_resumes_without_redoing_finished_runs(tiny_suite, local_grid, tmp_path):
    out = tmp_path / "grid"
    cmd = cli("bench", "--suite", str(tiny_suite), "--agents", ",".join(TINY_AGENTS), "--seeds", "1",
              "--workers", "1", "--out", str(out), "--quiet")
    first, second = (run_dir(out, agent, ENV, 0) for agent in TINY_AGENTS)
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for(lambda: (first / "result.json").exists() and (second / "checkpoint.pt").exists(), 240,
                 "the first run to finish and the second to checkpoint", proc)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the CLI and its pool worker
        proc.wait()
    assert not (second / "result.json").exists()
    finished_files = (first / "result.json", first / "eval.jsonl", first / "checkpoint.pt")
    untouched = {p: p.stat().st_mtime_ns for p in finished_files}

    done = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert "2 runs: 1 already done, 1 finished now" in done.stdout
    assert {p: p.stat().st_mtime_ns for p in untouched} == untouched
    assert read_result(second)["resumed"] is True
    assert _returns(out) == _returns(local_grid)  # the resumed grid reaches the uninterrupted results


@pytest.mark.slow
def test_ray_backend_gives_the_same_returns(tiny_suite, local_grid, tmp_path):
    pytest.importorskip("ray")
    from sslrl.experiments.backends import RayBackend

    specs = plan_grid(load_suite(str(tiny_suite)), TINY_AGENTS, [0], tmp_path)
    with RayBackend(num_cpus=2) as backend:
        import ray

        assert ray.util.get_node_ip_address() == "127.0.0.1"  # nothing listens beyond this machine
        report = run_grid(specs, backend, progress=False)
    assert not report.failed
    assert _returns(tmp_path) == _returns(local_grid)


def test_failed_runs_are_retried_and_reported(tmp_path):
    suite = Suite(name="flaky", envs=[ENV], train=dict(TINY_SUITE["train"]))
    specs = plan_grid(suite, ["drq"], [0, 1, 2], tmp_path)
    report = run_grid(specs, InlineBackend(), runner="tests.experiments.synthetic:flaky_run", retries=2,
                      progress=False, summary_dir=tmp_path)
    assert sorted(s.seed for s, _ in report.finished) == [0, 2]
    assert [(s.seed, e) for s, e in report.failed] == [(1, "RuntimeError: synthetic failure of seed 1")]
    log = (run_dir(tmp_path, "drq", ENV, 1) / "error.log").read_text()
    assert log.count("--- attempt") == 3 and "synthetic failure" in log
    assert (run_dir(tmp_path, "drq", ENV, 0) / "error.log").read_text().count("--- attempt") == 1
    assert "1 FAILED" in json.loads((tmp_path / "summary.json").read_text())["summary"]
    # Rerunning retries only the failed run.
    again = run_grid(specs, InlineBackend(), runner="tests.experiments.synthetic:flaky_run", retries=0,
                     progress=False)
    assert len(again.skipped) == 2 and [s.seed for s, _ in again.failed] == [1]


@pytest.mark.slow
def test_bench_refuses_other_settings_for_a_grid_that_ran(tiny_suite, local_grid):
    suite = load_suite(str(tiny_suite))
    with pytest.raises(ValueError, match="other settings .*agent.hidden_dim: 32 -> 64"):
        run_grid(plan_grid(suite, TINY_AGENTS, [0], local_grid, agent_overrides={"hidden_dim": 64}),
                 InlineBackend(), progress=False)


def test_bench_fails_early_and_clearly(tmp_path, capsys):
    from sslrl.experiments.cli import main

    with pytest.raises(ConfigError, match="magnitude 88 exceeds the stored frame size 40"):
        plan_grid(Suite(name="x", envs=[ENV], train={"image_size": 40}), ["elo-sac-v3"], [0], tmp_path)
    code = main(["bench", "--suite", "dmc6", "--agents", "no-such-agent", "--seeds", "1",
                 "--out", str(tmp_path / "bad")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "unknown agent preset 'no-such-agent'" in err and len(err.splitlines()) == 1, err
