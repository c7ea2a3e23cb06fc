"""The pre-training framework: configurations, SSL-only encoder training on a bag, online start from it."""

from __future__ import annotations

import json

import pytest
import torch

from sslrl.cli import main
from sslrl.envs import env_factory
from sslrl_core.config import ConfigError, TrainConfig, load_agent_config
from sslrl_core.logger import read_jsonl
from sslrl_core.pretrain import available_pretrain_configs, load_encoder, load_pretrain_config
from sslrl_core.workspace import Workspace
from tests.recording.helpers import TINY_TRAIN

TINY_AGENT = {"hidden_dim": 32, "batch_size": 8, "rl_aug": {"out_size": 32, "magnitude": 40},
              "ssl_aug": {"out_size": 32, "magnitude": 40}}


@pytest.mark.parametrize("name", available_pretrain_configs())
def test_every_configuration_loads_with_matched_steps(name):
    cfg = load_pretrain_config(name)
    load_agent_config(cfg.ssl_agent)
    load_agent_config(cfg.online_agent)
    assert cfg.total_env_steps == 200_000  # Longer-X matches the data + online steps of Pretrain-X
    assert (cfg.mode, cfg.data) == (("longer", "sac-aug-100") if name.startswith("longer") else
                                    ("pretrain", "random" if "random" in name else "sac-aug-100"))


def _workspace(tmp_path, name: str, init_encoder=None, **agent) -> Workspace:
    train_cfg = TrainConfig(env="dmc:cartpole-swingup", seed=3, steps=50, image_size=40, fast_render=True,
                            env_kwargs={"time_limit": 2}, init_encoder=init_encoder, eval_episodes=1)
    agent_cfg = load_agent_config("sac-aug-100", {**TINY_AGENT, **agent})
    return Workspace(train_cfg, agent_cfg, env_factory(train_cfg), tmp_path / name, progress=False)


@pytest.mark.slow
def test_pretrain_random_run_end_to_end_starts_online_from_the_encoder(tmp_path):
    config = tmp_path / "tiny.yaml"
    config.write_text("inherit: pretrain-random-curl\ncollect_steps: 200\nonline_steps: 200\npretrain_updates: 6\n")
    out = tmp_path / "exp"
    assert main(["pretrain", "run", str(config), "--out", str(out), *TINY_TRAIN]) == 0
    assert (out / "data" / "metadata.yaml").is_file()
    log = read_jsonl(out / "encoder.jsonl")
    assert log[-1]["update"] == 6 and "pretrain/ssl/curl/loss" in log[-1]
    assert read_jsonl(out / "online" / "eval.jsonl")[-1]["step"] == 200
    encoder = load_encoder(out / "encoder.pt")
    assert json.loads(encoder["info"])["transitions"] == 25  # 200 random env steps at action repeat 8

    # step 0 of an online run: every copy of the encoder holds the pre-trained weights
    ws = _workspace(tmp_path, "online", str(out / "encoder.pt"))
    weights = encoder["encoder"]
    for module in (ws.agent.critic.encoder, ws.agent.critic_target.encoder):
        assert all(torch.equal(v, weights[k]) for k, v in module.state_dict().items())
    assert ws.agent.actor.encoder.trunk is ws.agent.critic.encoder.trunk
    assert all(torch.equal(v, weights[f"head.{k}"]) for k, v in ws.agent.actor.encoder.head.state_dict().items())
    fresh = _workspace(tmp_path, "fresh").agent.critic.encoder.state_dict()
    assert not all(torch.equal(v, weights[k]) for k, v in fresh.items())  # pre-training moved the weights

    with pytest.raises(ConfigError, match="encoder config"):
        _workspace(tmp_path, "mismatch", str(out / "encoder.pt"), encoder={"tanh": True})

    # a second run skips the finished stages and resumes the online run
    assert main(["pretrain", "run", str(config), "--out", str(out), *TINY_TRAIN]) == 0
    assert read_jsonl(out / "online" / "eval.jsonl")[-1]["step"] == 200
