"""End to end: a tiny DMControl run trains, evaluates, checkpoints, is killed with SIGKILL and resumes
to exactly the results of an uninterrupted run."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from sim_twin.dmc import make_env
from sslrl.cli import main
from sslrl_core.checkpoint import load_checkpoint
from sslrl_core.logger import read_jsonl

TINY_RUN = [
    "--env", "dmc:cartpole-swingup", "--env-arg", "time_limit=2", "--agent", "sac-aug-100", "--seed", "3",
    "--steps", "1600", "--seed-steps", "50", "--batch-size", "8", "--image-size", "40",
    "--set", "rl_aug.out_size=32", "--set", "rl_aug.magnitude=40", "--set", "ssl_aug.out_size=32",
    "--set", "ssl_aug.magnitude=40", "--set", "hidden_dim=32", "--eval-every", "400", "--eval-episodes", "2",
    "--checkpoint-every", "400", "--fast-render", "--threads", "1", "--quiet",
]


def _cmd(out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "sslrl", "train", *TINY_RUN, "--out", str(out), *extra]


def _wait_for(predicate, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


def test_dmc_env_contract():
    env = make_env("cartpole-swingup", seed=0, image_size=40, fast_render=True, time_limit=1)
    obs, _ = env.reset(seed=0)
    assert obs.shape == (9, 40, 40) and obs.dtype == np.uint8
    assert np.array_equal(obs[:3], obs[6:])  # a fresh episode repeats its first frame
    assert env.get_wrapper_attr("action_repeat") == 8 and env.get_wrapper_attr("frame_stack") == 3
    steps, truncated = 0, False
    while not truncated:
        obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated
        steps += 1
    assert steps == 100 // 8 + 1  # 100 physics steps at action repeat 8
    with pytest.raises(ValueError, match="NaN"):
        env.step(np.array([np.nan], np.float32))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="unknown DMControl task"):
        make_env("cheetah-fly")


def test_dmc_env_is_deterministic_for_a_seed():
    def rollout():
        env = make_env("reacher-easy", seed=5, image_size=32, fast_render=True, time_limit=0.5)
        obs, _ = env.reset(seed=5)
        frames = [obs]
        for _ in range(3):
            frames.append(env.step(np.full(2, 0.3, np.float32))[0])
        return np.stack(frames)

    assert np.array_equal(rollout(), rollout())


@pytest.mark.slow
def test_train_kill_resume_matches_an_uninterrupted_run(tmp_path):
    full = tmp_path / "full"
    subprocess.run(_cmd(full), check=True, timeout=300, capture_output=True)

    killed = tmp_path / "killed"
    proc = subprocess.Popen(_cmd(killed), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        _wait_for(lambda: (killed / "checkpoint.pt").exists(), 240, "the first checkpoint")
        ckpt_step = load_checkpoint(killed / "checkpoint.pt")["counters"]["env_steps"]
        # Let it run past the checkpoint, so the kill loses work that the resume must redo.
        _wait_for(lambda: any(r["step"] > ckpt_step for r in read_jsonl(killed / "train.jsonl")), 240,
                  "training past the checkpoint")
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    assert proc.returncode == -signal.SIGKILL
    with pytest.raises(subprocess.CalledProcessError):  # refusing to overwrite a run without --resume
        subprocess.run(_cmd(killed), check=True, timeout=120, capture_output=True)
    result = subprocess.run(_cmd(killed, "--resume"), check=True, timeout=300, capture_output=True, text=True)
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["env_steps"] == 1600

    evals_full, evals_resumed = read_jsonl(full / "eval.jsonl"), read_jsonl(killed / "eval.jsonl")
    assert [e["step"] for e in evals_full] == [400, 800, 1200, 1600]
    assert evals_full == evals_resumed
    def timeless(run):  # wall-clock fields differ between runs; everything else must not
        return [{k: v for k, v in r.items() if k not in ("duration_s", "fps")} for r in read_jsonl(run / "train.jsonl")]

    assert timeless(full) == timeless(killed)
    a = load_checkpoint(full / "checkpoint.pt")["agent"]["actor"]
    b = load_checkpoint(killed / "checkpoint.pt")["agent"]["actor"]
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert (full / "tb").is_dir() and any((full / "tb").iterdir())
    assert (killed / "replay.npz").exists() and (killed / "config.yaml").exists()


@pytest.mark.parametrize("args, message", [
    (["--env", "dmc:cheetah-fly"], "unknown DMControl task"),
    (["--env", "gym:cartpole"], "unknown environment family"),
    (["--agent", "no-such-agent"], "unknown agent preset"),
    (["--set", "encoder.arch=vit"], "encoder.arch"),
])
def test_bad_input_gives_a_clear_error(tmp_path, capsys, args, message):
    # In this process: a subprocess per case would add only its start-up (the console script has its own test).
    code = main(["train", "--steps", "10", "--out", str(tmp_path / "x"), "--quiet", *args])
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err, err


def test_the_console_script_gives_the_same_one_line_error_and_exit_2(tmp_path):
    """End to end through the installed ``sslrl`` entry point (pyproject's [project.scripts])."""
    script = Path(sys.executable).with_name("sslrl")
    assert script.is_file(), f"{script}: the console script is not installed (pip install -e .)"
    proc = subprocess.run([str(script), "train", "--steps", "10", "--out", str(tmp_path / "x"), "--quiet",
                           "--agent", "no-such-agent"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.startswith("sslrl train: error: unknown agent preset 'no-such-agent'")
    assert len(proc.stderr.strip().splitlines()) == 1


@pytest.mark.slow
@pytest.mark.parametrize("preset, rl_m, ssl_m", [("elo-sac-v3", 36, 37), ("curl", 40, 40)])
def test_ssl_agents_train_a_few_hundred_steps(tmp_path, preset, rl_m, ssl_m):
    from sslrl.envs import env_factory
    from sslrl_core.config import TrainConfig, load_agent_config
    from sslrl_core.workspace import Workspace

    agent_cfg = load_agent_config(preset, {"batch_size": 8, "hidden_dim": 32,
                                           "rl_aug": {"out_size": 32, "magnitude": rl_m},
                                           "ssl_aug": {"out_size": 32, "magnitude": ssl_m}})
    train_cfg = TrainConfig(env="dmc:cartpole-swingup", seed=0, steps=1600, seed_steps=50, image_size=40,
                            fast_render=True, eval_every=800, eval_episodes=1, checkpoint_every=10_000,
                            env_kwargs={"time_limit": 2})
    result = Workspace(train_cfg, agent_cfg, env_factory(train_cfg), tmp_path, progress=False).train()
    assert result["env_steps"] == 1600 and np.isfinite(result["final_eval"]["mean_return"])
    records = read_jsonl(tmp_path / "train.jsonl")
    ssl_keys = {k for r in records for k in r if k.startswith("train/ssl/")}
    assert "train/ssl/total_loss" in ssl_keys
    if preset == "elo-sac-v3":  # DINO is off at log10 -4: every other loss of the combination is live
        active = {k.split("/")[2] for k in ssl_keys if k != "train/ssl/total_loss"}
        assert active == {"curl", "predict-fr-balanced", "extract-ar-balanced", "ae", "rotation-cls"}
    assert all(np.isfinite(r["train/ssl/total_loss"]) for r in records if "train/ssl/total_loss" in r)


def test_action_repeat_renders_once_and_matches_single_steps():
    repeated = make_env("cheetah-run", seed=2, image_size=32, fast_render=True, action_repeat=4, frame_stack=1)
    single = make_env("cheetah-run", seed=2, image_size=32, fast_render=True, action_repeat=1, frame_stack=1)
    repeated.reset(seed=2)
    single.reset(seed=2)
    action = np.full(6, 0.4, np.float32)
    obs4, reward4, *_ = repeated.step(action)
    total = 0.0
    for _ in range(4):
        obs1, reward1, *_ = single.step(action)
        total += reward1
    assert np.array_equal(obs4, obs1) and reward4 == pytest.approx(total)
