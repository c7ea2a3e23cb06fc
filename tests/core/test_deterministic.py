"""``--deterministic``: two runs with one seed write the same logs, line by line, once updates have started
(wall-time fields aside). Runs through ``sslrl train`` itself, on the twin reacher's pixels and on its state."""

from __future__ import annotations

import json

import pytest
import torch

from sslrl.cli import main

WALL_TIME_FIELDS = ("duration_s", "fps")
COMMON = ["--env", "twin:reacher", "--seed", "3", "--steps", "120", "--seed-steps", "40", "--eval-every", "40",
          "--first-eval", "80", "--eval-episodes", "1", "--env-arg", "episode_steps=20", "--batch-size", "8",
          "--hidden-dim", "16", "--checkpoint-every", "1000", "--no-buffer", "--threads", "1", "--deterministic",
          "--device", "cpu", "--quiet"]
PIXELS = ["--agent", "sac-aug-100", "--image-size", "40", "--fast-render", "--crop-size", "32",
          "--crop-magnitude", "40", "--set", "encoder.num_filters=8"]
STATE = ["--agent", "state-sac", "--env-arg", "obs_mode=state"]


@pytest.fixture()
def restore_torch_globals():
    threads, deterministic = torch.get_num_threads(), torch.are_deterministic_algorithms_enabled()
    cudnn = torch.backends.cudnn.deterministic, torch.backends.cudnn.benchmark
    yield
    torch.set_num_threads(threads)
    torch.use_deterministic_algorithms(deterministic)
    torch.backends.cudnn.deterministic, torch.backends.cudnn.benchmark = cudnn


def _log(path) -> list[dict]:
    return [{k: v for k, v in json.loads(line).items() if k not in WALL_TIME_FIELDS}
            for line in path.read_text().splitlines()]


@pytest.mark.parametrize("agent", [PIXELS, STATE], ids=["pixels", "state"])
def test_two_runs_with_one_seed_write_the_same_logs(tmp_path, capsys, restore_torch_globals, agent):
    for name in ("a", "b"):
        assert main(["train", *COMMON, *agent, "--out", str(tmp_path / name)]) == 0
    capsys.readouterr()
    train_a, train_b = _log(tmp_path / "a" / "train.jsonl"), _log(tmp_path / "b" / "train.jsonl")
    assert len(train_a) == 6 and any("train/critic_loss" in r for r in train_a)  # updates ran in most episodes
    for line_a, line_b in zip(train_a, train_b, strict=True):
        assert line_a == line_b
    eval_a = _log(tmp_path / "a" / "eval.jsonl")
    assert [r["step"] for r in eval_a] == [80, 120]  # none inside the 40 seed steps
    assert eval_a == _log(tmp_path / "b" / "eval.jsonl")
    assert torch.are_deterministic_algorithms_enabled()


def test_deterministic_refuses_asynchronous_updates(tmp_path, capsys, restore_torch_globals):
    code = main(["train", *COMMON, *STATE, "--mode", "async", "--out", str(tmp_path / "a")])
    assert code == 2 and "--deterministic needs --mode sync" in capsys.readouterr().err
