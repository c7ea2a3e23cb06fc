"""Environment faults (a failed reset, a step that times out) cut the episode, checkpoint the run and retry with
a backoff; a failed step is never stored; past the retry limit the run stops with one line, checkpointed."""

from __future__ import annotations

import gymnasium as gym
import pytest

from sslrl.envs import env_factory
from sslrl_core.checkpoint import load_checkpoint
from sslrl_core.config import TrainConfig
from sslrl_core.errors import EnvFault, FaultLimitError
from sslrl_core.logger import read_jsonl
from sslrl_core.workspace import Workspace
from tests.core.helpers import tiny_agent_config

EPISODE = 7  # agent steps of cartpole for 0.5 s at action repeat 8


class FaultyEnv(gym.Wrapper):
    """A real env whose reset or step raises EnvFault on chosen calls (as the robot's env does on a timeout)."""

    def __init__(self, env: gym.Env, failing_steps: set[int], failing_resets: set[int],
                 fail_from_step: int | None = None) -> None:
        super().__init__(env)
        self.failing_steps, self.failing_resets, self.fail_from_step = failing_steps, failing_resets, fail_from_step
        self.step_calls = self.reset_calls = self.completed_steps = 0

    def reset(self, **kwargs):
        self.reset_calls += 1
        if self.reset_calls in self.failing_resets:
            raise EnvFault(f"the reset failed (injected, call {self.reset_calls})")
        return self.env.reset(**kwargs)

    def step(self, action):
        self.step_calls += 1
        if self.step_calls in self.failing_steps or (self.fail_from_step and self.step_calls >= self.fail_from_step):
            raise EnvFault(f"no frame within 5 s (injected, call {self.step_calls})")
        self.completed_steps += 1
        return self.env.step(action)


def _workspace(out, faulty: dict, steps: int, retries: int = 5, resume: bool = False):
    cfg = TrainConfig(env="dmc:cartpole-swingup", seed=2, steps=steps, seed_steps=10, image_size=40, fast_render=True,
                      eval_every=0, eval_episodes=1, checkpoint_every=10_000, env_kwargs={"time_limit": 0.5},
                      num_threads=1, device="cpu", fault_retries=retries, fault_backoff_s=0.0)
    make = env_factory(cfg)
    envs = []

    def factory(seed: int) -> gym.Env:
        env = FaultyEnv(make(seed), **faulty) if not envs else make(seed)  # the train env only
        envs.append(env)
        return env

    ws = Workspace(cfg, tiny_agent_config(), factory, out, resume=resume, progress=False)
    return ws, envs[0]


def test_faults_cut_the_episode_are_never_stored_and_the_run_reaches_its_steps(tmp_path):
    steps = 6 * EPISODE * 8
    ws, env = _workspace(tmp_path / "run", {"failing_steps": {4, 20}, "failing_resets": {3}}, steps)
    result = ws.train()
    assert result["env_steps"] == steps and result["faults"] == 3
    faults = read_jsonl(tmp_path / "run" / "faults.jsonl")
    assert [(f["where"], f["in_a_row"]) for f in faults] == [("step", 1), ("reset", 1), ("step", 1)]
    # every stored transition is a completed step; the failed ones are not in the buffer
    assert ws.replay.transitions_written == env.completed_steps == steps // 8
    train = read_jsonl(tmp_path / "run" / "train.jsonl")
    cut = [r for r in train if r.get("cut_by_fault")]
    assert len(cut) == 2 and cut[0]["episode_length"] == 3  # steps 1-3 completed, the 4th failed
    assert sum(r["episode_length"] for r in train) <= steps // 8  # the last episode may still be open at the end


def test_a_fault_that_persists_stops_the_run_checkpointed_and_it_resumes(tmp_path):
    out = tmp_path / "run"
    ws, env = _workspace(out, {"failing_steps": set(), "failing_resets": set(), "fail_from_step": 2 * EPISODE + 3},
                         6 * EPISODE * 8, retries=2)
    with pytest.raises(FaultLimitError) as info:
        ws.train()
    message = str(info.value)
    assert "failed 3 times in a row" in message and "continue with --resume" in message
    assert len(message.splitlines()) == 1
    # the work up to the fault is checkpointed: two whole episodes and the cut third one's two steps
    saved = load_checkpoint(out)["counters"]
    assert saved["env_steps"] == (2 * EPISODE + 2) * 8 and saved["replay_transitions"] == env.completed_steps
    resumed, _ = _workspace(out, {"failing_steps": set(), "failing_resets": set()}, 6 * EPISODE * 8, resume=True)
    assert resumed.train()["env_steps"] == 6 * EPISODE * 8
