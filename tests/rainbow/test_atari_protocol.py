"""Atari as the authors ran it: a lost life ends a training episode only (evaluation plays whole games), learning
starts after the preset's 1600 steps, and data-efficient Rainbow acts with its noisy network from the first step."""

from __future__ import annotations

from sslrl.atari import make_env
from sslrl.experiments.grid import plan_grid
from sslrl.experiments.suites import Suite
from sslrl_core.rainbow.agent import RainbowAgent
from sslrl_core.workspace import Workspace
from tests.rainbow.helpers import tiny_rainbow_config, tiny_train_config


def _lose_a_life(env):
    lives = env.unwrapped.ale.lives()
    for t in range(2000):
        _, _, terminated, truncated, info = env.step(t % 2)  # FIRE serves the ball, nobody returns it
        if terminated or truncated or info["lives"] < lives:
            return terminated, info["lives"], lives
    raise AssertionError("no life was lost")


def test_training_env_ends_at_a_lost_life_evaluation_plays_on():
    train = make_env("breakout", seed=0, image_size=40)  # config/envs/atari.yaml: terminal_on_life_loss true
    train.reset(seed=0)
    terminated, now, before = _lose_a_life(train)
    assert terminated and now == before - 1
    evaluation = make_env("breakout", seed=0, image_size=40)
    evaluation.unwrapped.for_evaluation()
    evaluation.reset(seed=0)
    terminated, now, before = _lose_a_life(evaluation)
    assert not terminated and now == before - 1  # the game goes on


def test_workspace_evaluates_whole_games_and_noisy_net_acts_from_the_start(tmp_path, monkeypatch):
    def no_uniform_actions(self, rng):
        raise AssertionError("data-efficient Rainbow must not take uniform random seed actions")

    monkeypatch.setattr(RainbowAgent, "random_action", no_uniform_actions)
    from sslrl.envs import env_factory

    train_cfg = tiny_train_config(steps=240, eval_every=0)
    workspace = Workspace(train_cfg, tiny_rainbow_config(), env_factory(train_cfg), tmp_path, progress=False)
    assert workspace.env.unwrapped.terminal_on_life_loss and not workspace.eval_env.unwrapped.terminal_on_life_loss
    result = workspace.train()
    assert result["env_steps"] == 240


def test_uniform_seed_actions_remain_a_switch(tmp_path, monkeypatch):
    calls = []
    original = RainbowAgent.random_action
    monkeypatch.setattr(RainbowAgent, "random_action", lambda self, rng: calls.append(1) or original(self, rng))
    from sslrl.envs import env_factory

    train_cfg = tiny_train_config(steps=120, eval_every=0)
    agent_cfg = tiny_rainbow_config(rainbow={"uniform_seed_actions": True})
    Workspace(train_cfg, agent_cfg, env_factory(train_cfg), tmp_path, progress=False).train()
    assert len(calls) == 30  # every one of the 120 / 4 agent steps is within the 50 seed steps


def test_grid_takes_the_presets_1600_seed_steps_unless_the_suite_sets_them(tmp_path):
    suite = Suite(name="a", envs=["atari:pong"], train={"steps": 4000})
    (spec,) = plan_grid(suite, ["eff-rainbow"], [0], tmp_path)
    assert spec.train["seed_steps"] == 1600 and spec.train["image_size"] is None
    (sac,) = plan_grid(Suite(name="d", envs=["dmc:cheetah-run"]), ["sac-aug-100"], [0], tmp_path / "d")
    assert sac.train["seed_steps"] == 1000
    (elo,) = plan_grid(Suite(name="d", envs=["dmc:cheetah-run"]), ["elo-sac-v3"], [0], tmp_path / "e")
    assert elo.train["image_size"] == 116  # the preset's render size
    suite = Suite(name="b", envs=["atari:pong"], train={"seed_steps": 50, "image_size": 84})
    (spec,) = plan_grid(suite, ["eff-rainbow"], [0], tmp_path / "b")
    assert spec.train["seed_steps"] == 50
