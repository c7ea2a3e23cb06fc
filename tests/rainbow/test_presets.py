"""Every Rainbow preset trains on Atari through the Workspace; a run resumes exactly; the CLI entry point runs."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
import torch
import yaml

from sslrl_core.checkpoint import load_checkpoint
from sslrl_core.config import available_agents, load_agent_config
from sslrl_core.logger import read_jsonl
from tests.rainbow.helpers import TINY_IMAGE, run_workspace, tiny_rainbow_config, tiny_train_config

PAPER_PRESETS = ["eff-rainbow", "rainbow-aug", "rainbow-drq", "rainbow-curl", "rainbow-byol", "rainbow-rotation-cls",
                 "rainbow-ae", "rainbow-extract-a", "rainbow-extract-r", "rainbow-predict-f", "rainbow-predict-r",
                 "rainbow-predict-fr-balanced", "elo-rainbow"]
RAINBOW_PRESETS = [name for name in available_agents() if load_agent_config(name).algo == "rainbow"]


def test_every_paper_preset_exists():
    assert sorted(PAPER_PRESETS) == sorted(RAINBOW_PRESETS)
    elo = load_agent_config("elo-rainbow")
    assert {loss.name: loss.weight for loss in elo.ssl} == {"byol": 0.25, "predict-f": 1.054, "extract-r": 2.28,
                                                            "ae": 0.953, "rotation-cls": 0.591}


@pytest.mark.slow
@pytest.mark.parametrize("preset", RAINBOW_PRESETS)
def test_tiny_run_of_each_preset(preset, tmp_path):
    result = run_workspace(tiny_train_config(), tiny_rainbow_config(preset), tmp_path)
    assert result["env_steps"] == 600 and result["final_eval"] is not None
    records = list(read_jsonl(tmp_path / "train.jsonl"))
    trained = [r for r in records if "train/rl_loss" in r]
    assert trained and all(torch.isfinite(torch.tensor(r["train/total_loss"])) for r in trained)
    if load_agent_config(preset).ssl:
        assert any(key.startswith("train/ssl/") for key in trained[-1])
    state = load_checkpoint(tmp_path / "checkpoint.pt")
    assert state["agent"]["num_updates"] == 150 - 50
    saved = yaml.safe_load((tmp_path / "config.yaml").read_text())
    assert saved["agent"]["rainbow"]["ssl_coeff"] == 0.01  # the authors' coefficient on pong, resolved by the run


@pytest.mark.slow
def test_resume_replays_the_uninterrupted_run(tmp_path):
    agent_cfg = tiny_rainbow_config("rainbow-byol")
    full = tmp_path / "full"
    run_workspace(tiny_train_config(), agent_cfg, full)
    # Stop the second run exactly at an episode end (where the workspace checkpoints) and resume it.
    ends = [r["step"] for r in read_jsonl(full / "train.jsonl") if 250 <= r["step"] < 600]
    part = tmp_path / "part"
    run_workspace(tiny_train_config(steps=ends[0]), agent_cfg, part)
    run_workspace(tiny_train_config(), agent_cfg, part, resume=True)
    a, b = load_checkpoint(full / "checkpoint.pt"), load_checkpoint(part / "checkpoint.pt")
    assert a["counters"]["agent_steps"] == b["counters"]["agent_steps"] == 150
    for key in ("online", "target", "momentum_encoder", "ssl"):
        for name, tensor in a["agent"][key].items():
            torch.testing.assert_close(tensor, b["agent"][key][name], rtol=0, atol=0, msg=f"{key}.{name}")
    full_train = [r["episode_return"] for r in read_jsonl(full / "train.jsonl")]
    part_train = [r["episode_return"] for r in read_jsonl(part / "train.jsonl")]
    assert full_train == part_train


@pytest.mark.slow
def test_cli_smoke_run(tmp_path):
    out = tmp_path / "cli"
    cmd = [sys.executable, "-m", "sslrl", "train", "--env", "atari:pong", "--agent", "eff-rainbow", "--steps", "400",
           "--seed-steps", "50", "--batch-size", "4", "--image-size", str(TINY_IMAGE), "--set", "rainbow.aug_crop=36",
           "--set", "rainbow.hidden_dim=16", "--set", "rainbow.n_step=3", "--env-arg", "max_episode_frames=200",
           "--eval-episodes", "1", "--threads", "1", "--quiet", "--out", str(out)]
    done = subprocess.run(cmd, check=True, timeout=120, capture_output=True, text=True)
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["env_steps"] == 400 and (out / "checkpoint.pt").exists()


def test_cli_errors_are_clear(tmp_path, capsys):
    from sslrl.cli import main

    base = ["train", "--agent", "eff-rainbow", "--steps", "40", "--image-size", str(TINY_IMAGE), "--quiet"]
    assert main(base + ["--env", "atari:pongg", "--out", str(tmp_path / "a")]) == 2
    assert "unknown Atari game 'pongg'" in capsys.readouterr().err
    assert main(base + ["--env", "atari:pong", "--set", "rainbow.aug_crop=36", "--set", "ssl=[{name: curl-w-action}]",
                        "--out", str(tmp_path / "b")]) == 2
    assert "'curl-w-action' needs actor" in capsys.readouterr().err
