"""``load_run``: a run directory read back (configuration, agent, env spec), and its one-line errors."""

from __future__ import annotations

import shutil
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
import yaml

from sslrl.cli import main
from sslrl_core.checkpoint import CKPT_DIR, REPLAY, STATE, CheckpointError, latest_checkpoint, load_checkpoint
from sslrl_core.config import ConfigError
from sslrl_core.run import CONFIG, load_run

TINY = ["--env", "dmc:cartpole-swingup", "--env-arg", "time_limit=1", "--seed", "1", "--seed-steps", "20",
        "--batch-size", "8", "--image-size", "40", "--set", "rl_aug.out_size=32", "--set", "rl_aug.magnitude=40",
        "--set", "ssl_aug.out_size=32", "--set", "ssl_aug.magnitude=40", "--set", "hidden_dim=32",
        "--set", "encoder.num_filters=8", "--eval-every", "0", "--eval-episodes", "1", "--fast-render",
        "--threads", "1", "--quiet", "--replay-capacity", "200"]
"""One 1 s cartpole episode (13 agent steps at action repeat 8) and its evaluation: a checkpoint in seconds."""


@pytest.fixture(scope="module")
def run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "run"
    assert main(["train", *TINY, "--steps", "104", "--out", str(out)]) == 0
    return out


def _same_weights(agent, state) -> bool:
    mine = agent.state_dict()
    return all(torch.equal(mine["actor"][k], state["actor"][k]) for k in state["actor"])


def test_a_run_comes_back_with_its_config_env_spec_and_agent(run):
    loaded = load_run(run)
    saved = yaml.safe_load((run / CONFIG).read_text())
    assert loaded.run_dir == run and loaded.checkpoint == latest_checkpoint(run) / STATE
    assert loaded.train.env == "dmc:cartpole-swingup" and loaded.train.image_size == 40
    assert loaded.agent_config.hidden_dim == 32 and loaded.agent_config.name == saved["agent"]["name"]
    spec = loaded.env
    # the family's defaults, resolved: DMControl stacks 3 frames, cartpole repeats actions 8 times
    assert (spec.name, spec.image_size, spec.frame_stack, spec.action_repeat) == ("dmc:cartpole-swingup", 40, 3, 8)
    assert spec.obs_shape == (9, 40, 40) and spec.actions() == gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
    assert loaded.env_steps == 104 and np.isfinite(loaded.score) and len(loaded.eval_history) == 1
    agent = loaded.make_agent()
    assert _same_weights(agent, load_checkpoint(run)["agent"])
    obs = np.zeros(spec.obs_shape, np.uint8)
    assert np.array_equal(agent.act(obs, 0, eval_mode=True), loaded.make_agent().act(obs, 0, eval_mode=True))
    # the same run through its checkpoint directory, its checkpoint file and the top-level link
    for path in (latest_checkpoint(run), latest_checkpoint(run) / STATE, run / STATE):
        other = load_run(path)
        assert other.run_dir == run and other.train == loaded.train and other.env == spec


def test_an_old_run_without_env_spec_or_manifest_loads_with_spaces_given(run, tmp_path):
    old = tmp_path / "old"
    shutil.copytree(run, old, symlinks=True)
    ckpt = latest_checkpoint(old)
    for name in (STATE, REPLAY):  # the layout before checkpoints had manifests
        (old / name).unlink()
        shutil.copy(ckpt / name, old / name)
    shutil.rmtree(old / CKPT_DIR)
    doc = yaml.safe_load((old / CONFIG).read_text())
    del doc["env"]
    (old / CONFIG).write_text(yaml.safe_dump(doc))
    loaded = load_run(old)
    assert loaded.checkpoint == old / STATE
    assert (loaded.env.frame_stack, loaded.env.action_repeat, loaded.env.obs_shape) == (None, None, None)
    with pytest.raises(ConfigError, match="predates the recorded env spec"):
        loaded.make_agent()
    agent = loaded.make_agent("cpu", 0, gym.spaces.Box(0, 255, (9, 40, 40), np.uint8),
                              gym.spaces.Box(-1.0, 1.0, (1,), np.float32), 3)
    assert _same_weights(agent, load_checkpoint(old)["agent"])
    (old / CONFIG).unlink()  # a checkpoint alone: the configuration inside it
    assert load_run(old).train == loaded.train
    with pytest.raises(ValueError, match="does not fit observations"):
        loaded.make_agent("cpu", 0, gym.spaces.Box(0, 255, (6, 40, 40), np.uint8),
                          gym.spaces.Box(-1.0, 1.0, (1,), np.float32), 2)


def _broken(run: Path, tmp_path: Path, what: str) -> Path:
    out = tmp_path / what
    if what == "missing":
        return out
    out.mkdir()
    if what == "empty":
        return out
    if what == "no-checkpoint":
        shutil.copy(run / CONFIG, out / CONFIG)
        return out
    shutil.copytree(run, out, symlinks=True, dirs_exist_ok=True)
    if what == "yaml":
        (out / CONFIG).write_text("train: [unclosed\n")
    elif what == "sections":
        (out / CONFIG).write_text(yaml.safe_dump({"train": {"env": "dmc:cartpole-swingup"}}))
    elif what == "key":
        doc = yaml.safe_load((out / CONFIG).read_text())
        doc["train"]["stpes"] = 3
        (out / CONFIG).write_text(yaml.safe_dump(doc))
    elif what == "checkpoint":
        path = latest_checkpoint(out) / STATE
        path.write_bytes(path.read_bytes()[:100])
    return out


@pytest.mark.parametrize("what, error, message", [
    ("missing", FileNotFoundError, "no such run directory"),
    ("empty", FileNotFoundError, r"not a training run \(no config.yaml and no checkpoint"),
    ("no-checkpoint", FileNotFoundError, "the run has no checkpoint"),
    ("yaml", ConfigError, "config.yaml: not a readable run configuration"),
    ("sections", ConfigError, r"config.yaml: not a run configuration \(no agent section\)"),
    ("key", ConfigError, r"config.yaml: train: unknown key\(s\) \['stpes'\]"),
    ("checkpoint", CheckpointError, "truncated or was replaced"),
])
def test_what_is_not_a_usable_run_is_one_line(run, tmp_path, what, error, message):
    path = _broken(run, tmp_path, what)
    with pytest.raises(error, match=message) as info:
        load_run(path)
    assert "\n" not in str(info.value) and str(path) in str(info.value)


def test_the_tools_that_read_runs_say_it_in_one_line_and_exit_2(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    code = main(["video", "--checkpoint", str(empty), "--out", str(tmp_path / "v.mp4")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.splitlines() == [err] and "not a training run" in err and str(empty) in err
    assert not (tmp_path / "v.mp4").exists()  # refused before the video file was opened
    code = main(["analysis", "metrics", "--checkpoint", str(empty), "--dataset", str(tmp_path)])
    err = capsys.readouterr().err.strip()
    assert code == 2 and err.splitlines() == [err]


def test_float_settings_take_exponents_without_a_dot():
    """PyYAML reads `1e-3` as a string (YAML 1.1); `--set alpha_lr=1e-3` must still mean 0.001."""
    from sslrl_core.config import load_agent_config, parse_overrides

    assert load_agent_config("sac-aug-100", parse_overrides(["alpha_lr=1e-3"])).alpha_lr == 0.001
    with pytest.raises(ConfigError, match="alpha_lr: expected float, got 'abc'"):
        load_agent_config("sac-aug-100", parse_overrides(["alpha_lr=abc"]))
