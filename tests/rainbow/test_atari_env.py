"""The Atari env: the paper's preprocessing, determinism for a seed, life loss, state round trip, errors."""

from __future__ import annotations

import numpy as np
import pytest

from sslrl.atari import make_env


def test_env_contract():
    env = make_env("pong", seed=0)
    obs, info = env.reset(seed=0)
    assert obs.shape == (4, 84, 84) and obs.dtype == np.uint8 and env.observation_space.contains(obs)
    assert np.array_equal(obs[0], obs[3])  # a fresh episode repeats its first frame
    assert env.get_wrapper_attr("frame_stack") == 4 and env.get_wrapper_attr("action_repeat") == 4
    assert env.action_space.n == 6
    frames_before = env.unwrapped.ale.getEpisodeFrameNumber()
    obs, reward, terminated, truncated, _ = env.step(0)
    assert env.unwrapped.ale.getEpisodeFrameNumber() - frames_before == 4  # frameskip 4
    assert isinstance(reward, float) and not terminated and not truncated
    with pytest.raises(ValueError, match="integer"):
        env.step(6)


def test_episode_cap_truncates():
    env = make_env("pong", seed=0, max_episode_frames=120, noop_max=0)
    env.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(1)
        steps += 1
    assert truncated and not terminated and steps == 30


def _rollout(seed: int, steps: int = 40) -> np.ndarray:
    env = make_env("frostbite", seed=seed, image_size=40)
    frames = [env.reset(seed=seed)[0]]
    for t in range(steps):
        frames.append(env.step(t % env.action_space.n)[0])
    return np.stack(frames)


def test_same_seed_same_frames():
    first = _rollout(3)
    assert first.shape[1:] == (4, 40, 40)
    np.testing.assert_array_equal(first, _rollout(3))


def test_life_loss_is_terminal_when_asked_and_the_game_continues():
    env = make_env("breakout", seed=0, image_size=40, terminal_on_life_loss=True)
    env.reset(seed=0)
    lives = env.unwrapped.ale.lives()
    for t in range(2000):
        _, _, terminated, truncated, info = env.step(t % 2)  # FIRE serves the ball, nobody returns it
        if terminated or truncated:
            break
    assert terminated and info["lives"] == lives - 1
    env.reset()
    assert env.unwrapped.ale.lives() == lives - 1  # same game, one life fewer


def test_state_round_trip_replays_the_next_episode():
    env = make_env("pong", seed=4, image_size=40)
    env.reset(seed=4)
    for _ in range(5):
        env.step(2)
    state = env.unwrapped.state_dict()
    first = [env.reset()[0]] + [env.step(3)[0] for _ in range(10)]
    other = make_env("pong", seed=99, image_size=40)
    other.unwrapped.load_state_dict(state)
    second = [other.reset()[0]] + [other.step(3)[0] for _ in range(10)]
    np.testing.assert_array_equal(np.stack(first), np.stack(second))


def test_unknown_game_lists_the_paper_games():
    with pytest.raises(ValueError, match="unknown Atari game 'pongg'.*frostbite.*every ALE game"):
        make_env("pongg")
