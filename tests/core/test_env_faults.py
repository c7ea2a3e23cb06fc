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


class EpisodeLedger(FaultyEnv):
    """FaultyEnv that also writes down the return of every episode it ran to its end (not cut by a fault)."""

    def __init__(self, env: gym.Env, **faulty) -> None:
        super().__init__(env, **faulty)
        self.complete_returns: list[float] = []
        self._total = 0.0

    def reset(self, **kwargs):
        self._total = 0.0
        return super().reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        self._total += float(reward)
        if terminated or truncated:
            self.complete_returns.append(self._total)
        return obs, reward, terminated, truncated, info


def test_a_fault_during_evaluation_reruns_the_episode_and_never_scores_a_partial_return(tmp_path):
    out = tmp_path / "run"
    cfg = TrainConfig(env="dmc:cartpole-swingup", seed=2, steps=2 * EPISODE * 8, seed_steps=10, image_size=40,
                      fast_render=True, eval_every=EPISODE * 8, eval_episodes=2, checkpoint_every=10_000,
                      env_kwargs={"time_limit": 0.5}, num_threads=1, device="cpu", fault_retries=2,
                      fault_backoff_s=0.0)
    make = env_factory(cfg)
    envs = []

    def factory(seed: int) -> gym.Env:  # the eval env fails its 3rd step, its 2nd reset and its 12th step
        env = make(seed) if not envs else EpisodeLedger(make(seed), failing_steps={3, 12}, failing_resets={2})
        envs.append(env)
        return env

    result = Workspace(cfg, tiny_agent_config(), factory, out, progress=False).train()
    eval_env = envs[1]
    assert result["env_steps"] == 2 * EPISODE * 8 and result["faults"] == 3
    faults = read_jsonl(out / "faults.jsonl")
    # the failed re-run's reset follows the cut episode with no complete episode between: two in a row
    assert [(f["where"], f["in_a_row"]) for f in faults] == [("eval", 1), ("eval", 2), ("eval", 1)], faults
    evals = read_jsonl(out / "eval.jsonl")
    assert [e["step"] for e in evals] == [EPISODE * 8, 2 * EPISODE * 8]
    # exactly eval_episodes complete episodes per evaluation, and their returns are those of whole episodes
    assert all(len(e["returns"]) == 2 for e in evals)
    assert [r for e in evals for r in e["returns"]] == eval_env.complete_returns
    assert eval_env.completed_steps == 4 * EPISODE + 2 + 1  # 4 whole episodes, and the cut ones' 2 and 1 steps


def test_eval_faults_in_a_row_past_the_limit_stop_the_run(tmp_path):
    cfg = TrainConfig(env="dmc:cartpole-swingup", seed=2, steps=EPISODE * 8, seed_steps=10, image_size=40,
                      fast_render=True, eval_every=0, eval_episodes=1, checkpoint_every=10_000,
                      env_kwargs={"time_limit": 0.5}, num_threads=1, device="cpu", fault_retries=1,
                      fault_backoff_s=0.0)
    make = env_factory(cfg)
    envs = []

    def factory(seed: int) -> gym.Env:
        env = make(seed) if not envs else FaultyEnv(make(seed), set(), set(), fail_from_step=2)
        envs.append(env)
        return env

    with pytest.raises(FaultLimitError, match="eval failed 2 times in a row"):
        Workspace(cfg, tiny_agent_config(), factory, tmp_path / "run", progress=False).train()


class HoldingEnv(FaultyEnv):
    """FaultyEnv with the robot env's operator hold: records each hold and is 'released' at once."""

    def __init__(self, env: gym.Env, operator_steps: set[int], **faulty) -> None:
        super().__init__(env, **faulty)
        self.operator_steps = operator_steps
        self.holds: list[tuple[str, str]] = []

    def step(self, action):
        if self.step_calls + 1 in self.operator_steps:
            self.step_calls += 1
            raise EnvFault("the arm reported a link fault (injected)", action="check the USB cable",
                           needs_operator=True)
        return super().step(action)

    def hold_for_operator(self, reason: str, action: str) -> bool:
        self.holds.append((reason, action))
        return True


def test_faults_that_need_a_person_and_the_fault_limit_hold_the_arm_and_the_run_carries_on(tmp_path):
    steps = 5 * EPISODE * 8
    cfg = TrainConfig(env="dmc:cartpole-swingup", seed=2, steps=steps, seed_steps=10, image_size=40, fast_render=True,
                      eval_every=0, eval_episodes=1, checkpoint_every=10_000, env_kwargs={"time_limit": 0.5},
                      num_threads=1, device="cpu", fault_retries=2, fault_backoff_s=0.0)
    make = env_factory(cfg)
    envs = []

    def factory(seed: int) -> gym.Env:  # a link fault at step call 5; resets 3, 4, 5 fail (limit 2)
        env = HoldingEnv(make(seed), {5}, failing_steps=set(), failing_resets={3, 4, 5}) if not envs else make(seed)
        envs.append(env)
        return env

    ws = Workspace(cfg, tiny_agent_config(), factory, tmp_path / "held", progress=False)
    states = []
    ws.status_hooks.append(lambda state, message, values: states.append(state))
    result = ws.train()
    env = envs[0]
    assert result["env_steps"] == steps and result["faults"] == 4
    assert len(env.holds) == 2  # the link fault at once; the reset only once it failed 3 times in a row
    assert "link fault" in env.holds[0][0] and env.holds[0][1] == "check the USB cable"
    assert "failed 3 times in a row" in env.holds[1][0]
    faults = read_jsonl(tmp_path / "held" / "faults.jsonl")
    released = [f for f in faults if "released_after_s" in f]
    assert len(released) == 2 and faults[0]["needs_operator"] is True
    assert ws.replay.transitions_written == env.completed_steps == steps // 8
    assert "fault" in states and states[-1] == "finished"
