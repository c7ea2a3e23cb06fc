"""Asynchronous updates: the loop keeps going while another process learns, bounded per step, resumable."""

from __future__ import annotations

import numpy as np
import pytest

from sslrl.envs import env_factory
from sslrl_core.config import TrainConfig, load_agent_config
from sslrl_core.logger import read_jsonl
from sslrl_core.workspace import Workspace


def _configs(steps: int):
    agent = load_agent_config("sac-aug-100", {"batch_size": 8, "hidden_dim": 32,
                                              "rl_aug": {"out_size": 32, "magnitude": 40},
                                              "ssl_aug": {"out_size": 32, "magnitude": 40}})
    train = TrainConfig(env="dmc:cartpole-swingup", steps=steps, seed_steps=50, image_size=40, fast_render=True,
                        eval_every=800, eval_episodes=1, checkpoint_every=400, env_kwargs={"time_limit": 2},
                        num_threads=1)
    return train, agent


@pytest.mark.slow
def test_async_training_runs_bounded_and_resumes(tmp_path):
    train, agent = _configs(1200)
    result = Workspace(train, agent, env_factory(train), tmp_path, progress=False, async_updates=True,
                       max_updates_per_step=0.5).train()
    assert result["env_steps"] == 1200 and np.isfinite(result["final_eval"]["mean_return"])
    records = [r for r in read_jsonl(tmp_path / "train.jsonl") if "async/updates" in r]
    assert records, "the update process never reported"
    for r in records:  # never more than max_updates_per_step updates per collected transition
        assert r["async/updates"] <= 0.5 * r["async/transitions"] + 1
    train2, _ = _configs(1600)
    resumed = Workspace(train2, agent, env_factory(train2), tmp_path, resume=True, progress=False,
                        async_updates=True, max_updates_per_step=0.5).train()
    assert resumed["env_steps"] == 1600
