"""One training run: collect, update, evaluate, log, checkpoint, resume.

Checkpoints are written at episode boundaries (agent, optimisers, replay buffer, every RNG, both envs'
RNG states, the counters and the byte offsets of the logs), as one atomic unit (``sslrl_core.checkpoint``), so
``resume`` replays exactly the run that was killed, whenever it was killed.

A run saved without its replay buffer (``--no-buffer``) resumes with an empty buffer and new seed steps: random
actions and no updates until the buffer again holds ``seed_steps`` transitions. Such a resume is not exact.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import asdict
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch
import yaml
from tqdm import tqdm

from sslrl_core.agents import build_agent, check_observations
from sslrl_core.checkpoint import (
    MANIFEST,
    REPLAY,
    STATE,
    CheckpointError,
    clean_checkpoints,
    from_plain,
    has_checkpoint,
    latest_checkpoint,
    legacy_checkpoint,
    read_state,
    state_writer,
    to_plain,
    write_checkpoint,
)
from sslrl_core.config import (
    AgentConfig,
    ConfigError,
    TrainConfig,
    rainbow_for_env,
    validate_agent_bounds,
    validate_train_config,
)
from sslrl_core.determinism import make_deterministic
from sslrl_core.errors import EnvFault, FaultLimitError
from sslrl_core.logger import RunLogger
from sslrl_core.metrics import MetricMeans
from sslrl_core.observers import TransitionObserver
from sslrl_core.run import CONFIG, checkpoint_files, env_spec_record
from sslrl_core.stop import install_stop_handler, restore_handlers, stop_requested

EnvFactory = Callable[[int], gym.Env]
"""Builds an env for a seed (the train env gets ``seed``, the eval env ``seed + EVAL_SEED_OFFSET``)."""

EVAL_SEED_OFFSET = 100_000
CHECKPOINT = STATE
"""The latest checkpoint's state file, as the run directory shows it (a symlink into ``ckpt/latest``)."""
LOGS = ("train.jsonl", "eval.jsonl", "faults.jsonl")
FRESH_START_LEFTOVERS = (*LOGS, "tb", "ckpt", "config.yaml")
"""What a run killed before its first checkpoint leaves; a fresh start removes it instead of appending to it."""


FAULT = "env_fault"
"""``info`` key of the EnvFault that FaultGuard caught."""


class FaultGuard(gym.Wrapper):
    """The train env, with an EnvFault (a failed reset, a timeout on the robot) turned into a None observation and
    the fault in ``info[FAULT]``, which the training loop handles between two lines instead of unwinding."""

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        try:
            return self.env.reset(**kwargs)
        except EnvFault as fault:
            return None, {FAULT: fault}

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        try:
            return self.env.step(action)
        except EnvFault as fault:
            return None, 0.0, False, False, {FAULT: fault}


def resolve_device(name: str) -> torch.device:
    """The torch device for ``--device``; a device this machine or this torch build lacks is a ConfigError."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        device = torch.device(name)
    except RuntimeError:
        raise ConfigError(f"--device {name!r}: not a device name (auto, cpu, cuda, cuda:1, ...)") from None
    if device.type == "cuda":
        if not torch.cuda.is_available():
            build = "this torch build has no CUDA" if torch.version.cuda is None else "no CUDA GPU is visible"
            raise ConfigError(f"--device {name}: {build} (torch {torch.__version__}); use --device cpu or auto")
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise ConfigError(f"--device {name}: this machine has {torch.cuda.device_count()} CUDA device(s)")
    elif device.type == "mps" and not torch.backends.mps.is_available():
        raise ConfigError(f"--device {name}: MPS is not available here; use --device cpu or auto")
    return device


def _lock_run(out_dir: Path) -> Any:
    """An exclusive lock on the run directory for this workspace's life: a second training of the same directory
    (which would remove the first one's checkpoint in progress and interleave its logs) is refused."""
    import fcntl

    out_dir.mkdir(parents=True, exist_ok=True)
    fh = open(out_dir / ".train.lock", "a+")  # noqa: SIM115 - held until train() ends
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        fh.close()
        raise FileExistsError(f"{out_dir} is being trained by another process; wait for it or stop it") from None
    return fh


class ProgressLines:
    """Progress where no terminal shows a bar: one plain line every ``every`` env steps (steps, steps/s, ETA, the
    last episode's return) on stderr."""

    def __init__(self, total: int, start: int, every: int) -> None:
        self.total, self.start, self.every = total, start, every
        self.t0 = time.monotonic()
        self.next = (start // every + 1) * every
        self.last_return: float | None = None

    def update(self, step: int) -> None:
        if step < self.next:
            return
        self.next = (step // self.every + 1) * self.every
        rate = (step - self.start) / max(time.monotonic() - self.t0, 1e-9)
        eta = format_duration((self.total - step) / rate) if rate > 0 else "?"
        ret = "" if self.last_return is None else f", last return {self.last_return:.2f}"
        print(f"step {step}/{self.total} ({100 * step / self.total:.0f}%), {rate:.1f} steps/s, ETA {eta}{ret}",
              file=sys.stderr, flush=True)


def format_duration(seconds: float) -> str:
    seconds = int(round(seconds))
    if seconds >= 3600:
        return f"{seconds // 3600}h{seconds % 3600 // 60:02d}m"
    return f"{seconds // 60}m{seconds % 60:02d}s" if seconds >= 60 else f"{seconds}s"


def latest_step(out_dir: Path) -> int | None:
    """The env step of a run's latest checkpoint (None without one)."""
    ckpt = latest_checkpoint(out_dir)
    if ckpt is not None:
        try:
            return int(json.loads((ckpt / MANIFEST).read_text())["step"])
        except (OSError, ValueError, KeyError):
            return None
    legacy = legacy_checkpoint(out_dir)
    return None if legacy is None else int(read_state(legacy)["counters"]["env_steps"])


def config_differences(saved: Any, given: Any, prefix: str = "") -> list[str]:
    """Each field where two configuration dicts differ: "agent encoder.feature_dim was 50, given 64"."""
    if isinstance(saved, dict) and isinstance(given, dict):
        out = []
        for key in [*saved, *(k for k in given if k not in saved)]:
            name = f"{prefix}{key}" if not prefix or prefix.endswith(" ") else f"{prefix}.{key}"
            out += config_differences(saved.get(key), given.get(key), name)
        return out
    return [] if saved == given else [f"{prefix} was {saved!r}, given {given!r}"]


def _env_state(env: gym.Env) -> dict[str, Any]:
    fn = getattr(env.unwrapped, "state_dict", None)
    return to_plain(fn()) if fn else {}


def _load_env_state(env: gym.Env, state: dict[str, Any]) -> None:
    fn = getattr(env.unwrapped, "load_state_dict", None)
    if fn and state:
        fn(from_plain(state))


class Workspace:
    def __init__(self, train_cfg: TrainConfig, agent_cfg: AgentConfig, env_factory: EnvFactory,
                 out_dir: str | Path, resume: bool = False, progress: bool | str = True,
                 observers: list[TransitionObserver] | None = None, async_updates: bool = False,
                 max_updates_per_step: float = 1.0, graceful_stop: bool = False,
                 stop_cuts_episode: bool = False) -> None:
        agent_cfg = rainbow_for_env(agent_cfg, train_cfg.env)  # the authors' per-game Rainbow SSL coefficient
        self.cfg = train_cfg
        self.graceful_stop = graceful_stop
        """Ctrl-C, SIGTERM and SIGHUP checkpoint at the end of the current episode before stopping (a second one
        stops at once; ``sslrl_core.stop``)."""
        self.stop_cuts_episode = stop_cuts_episode
        """A stop request cuts the current episode after the step in flight, as an environment fault does, and
        checkpoints then (the robot: its episode cannot wait while its stack is being stopped)."""
        self.observers = list(observers or [])
        self.status_hooks: list[Callable[[str, str, dict[str, Any]], None]] = []
        """Called with (state, message, values) as the run's state changes: running, fault, retrying, finished,
        stopped (the ROS learner publishes them on /learner/status)."""
        self.agent_cfg = agent_cfg
        self.out_dir = Path(out_dir)
        self.progress = progress
        validate_train_config(train_cfg)
        validate_agent_bounds(agent_cfg)
        if has_checkpoint(self.out_dir) and not resume:
            raise FileExistsError(f"{self.out_dir} already holds a run; pass --resume to continue it "
                                  "or choose another --out")
        if resume and not has_checkpoint(self.out_dir):
            raise FileNotFoundError(f"nothing to resume: {self.out_dir} holds no checkpoint")
        if train_cfg.deterministic:
            if async_updates:
                raise ConfigError("--deterministic needs --mode sync: asynchronous updates depend on timing")
            make_deterministic(train_cfg.seed, train_cfg.num_threads)
        elif train_cfg.num_threads is not None:
            torch.set_num_threads(train_cfg.num_threads)
        torch.manual_seed(train_cfg.seed)
        self.device = resolve_device(train_cfg.device)
        self._lock = _lock_run(self.out_dir)
        clean_checkpoints(self.out_dir)  # what a kill inside a checkpoint write left behind

        self.env = FaultGuard(env_factory(train_cfg.seed))
        self.eval_env = env_factory(train_cfg.seed + EVAL_SEED_OFFSET)
        for_evaluation = getattr(self.eval_env.unwrapped, "for_evaluation", None)
        if for_evaluation is not None:  # e.g. Atari: training ends episodes at a lost life, evaluation plays games
            for_evaluation()
        obs_space = self.env.observation_space
        check_observations(agent_cfg, obs_space)  # pixels for the pixel agents, a state vector for state-sac
        self.obs_shape = tuple(obs_space.shape)
        self.frame_stack = int(self.env.get_wrapper_attr("frame_stack"))
        self.action_repeat = int(self.env.get_wrapper_attr("action_repeat"))

        if async_updates:  # real-time control: updates in another process (sslrl_core.async_updates)
            from sslrl_core.async_updates import AsyncSACAgent

            self.agent = AsyncSACAgent(agent_cfg, self.obs_shape, int(np.prod(self.env.action_space.shape)),
                                       self.device, self.frame_stack, train_cfg.seed, train_cfg.replay_capacity,
                                       max_updates_per_step, threads=train_cfg.num_threads or 1)
        else:
            self.agent = build_agent(agent_cfg, obs_space, self.env.action_space, self.device,
                                     frame_stack=self.frame_stack, seed=train_cfg.seed)
        if train_cfg.init_encoder and not resume:  # Pretrain-X: a fresh run starts from a pre-trained encoder
            from sslrl_core.pretrain import init_agent_encoder

            init_agent_encoder(self.agent, train_cfg.init_encoder)
        self.replay = self.agent.make_replay(train_cfg.replay_capacity)
        self.rng = np.random.default_rng(train_cfg.seed)
        self.env_steps = 0
        self.agent_steps = 0
        self.episode = 0
        self.next_eval = 0
        self.next_checkpoint = train_cfg.checkpoint_every
        self._checkpoint_t = time.monotonic()
        """When the last checkpoint was written (or the run started): ``checkpoint_every_s`` counts from it."""
        self.faults = 0
        self._faults_in_a_row = 0
        self.learn_from = 0
        """No updates before this agent step (a resume without a replay buffer refills it first)."""
        self.eval_history: list[dict[str, Any]] = []
        self._log_offsets: dict[str, int] | None = None
        if resume:
            self._load()
            self._truncate_logs()
        else:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            self._remove_leftovers()
            env_spec = env_spec_record(self.env, train_cfg.env)  # what load_run builds the agent from
            (self.out_dir / CONFIG).write_text(yaml.safe_dump(
                {"train": asdict(train_cfg), "agent": asdict(agent_cfg), "env": env_spec}, sort_keys=False))
        self.logger = RunLogger(self.out_dir, resume_step=self.env_steps if resume else None)

    # --- the loop ------------------------------------------------------------------------------------
    def train(self) -> dict[str, Any]:
        cfg = self.cfg
        previous_handlers = None
        if self.graceful_stop and threading.current_thread() is threading.main_thread():
            previous_handlers = install_stop_handler()
        # progress: True, a tqdm bar on a terminal, else (a file, a pipe, a batch system) a plain line every
        # log_every env steps; "lines", one printed line per episode and evaluation (for logs that a launcher
        # prefixes line by line); False, silent.
        live = self.progress is True and sys.stderr.isatty()
        bar = tqdm(total=cfg.steps, initial=self.env_steps, unit="step", disable=not live,
                   desc=f"{self.agent_cfg.name} {cfg.env} s{cfg.seed}", dynamic_ncols=True)
        lines = ProgressLines(cfg.steps, self.env_steps, cfg.log_every) if self.progress is True and not live \
            else None
        obs = None
        episode_return, episode_len, episode_t0 = 0.0, 0, time.time()
        metrics = MetricMeans()  # read from the device once per episode, not once per update
        self._status("running", f"training from env step {self.env_steps} to {cfg.steps}")
        try:
            while self.env_steps < cfg.steps:
                if obs is None and stop_requested():
                    # Between episodes the state is fully captured: this checkpoint resumes exactly.
                    if self.env_steps > 0 and latest_step(self.out_dir) != self.env_steps:
                        self._save()
                    raise KeyboardInterrupt
                if obs is None:
                    self._episode_boundary()
                    obs, reset_info = self.env.reset(seed=cfg.seed if self.episode == 0 else None)
                    if obs is None:  # an environment fault (FaultGuard): no episode started
                        self._ride_through(reset_info[FAULT], "reset")
                        continue
                    self.replay.add_reset(obs)
                    for observer in self.observers:
                        observer.on_reset(obs, reset_info)
                    episode_return, episode_len, episode_t0 = 0.0, 0, time.time()
                # Seed steps (and new ones after a --no-buffer resume, learn_from) take no updates; their actions
                # are uniform, except for agents whose own exploration acts from the start (Rainbow's noisy net).
                seeding = self.agent_steps < max(cfg.seed_steps, self.learn_from)
                if seeding and self.agent.uniform_seed_actions:
                    action = self.agent.random_action(self.rng)
                elif seeding:
                    action = self.agent.act(obs, self.agent_steps, eval_mode=False)
                else:
                    action = self.agent.act(obs, self.agent_steps, eval_mode=False)
                    metrics.add(self.agent.train_step(self.replay, self.rng, self.agent_steps))
                next_obs, reward, terminated, truncated, info = self.env.step(action)
                if next_obs is None:  # an environment fault (FaultGuard): the step never completed, nothing stored
                    obs = None
                    self.episode += 1
                    self.logger.log("train", {"step": self.env_steps, "episode": self.episode,
                                              "episode_return": episode_return, "episode_length": episode_len,
                                              "cut_by_fault": True})
                    self._ride_through(info[FAULT], "step")
                    continue
                self._faults_in_a_row = 0
                self.replay.add(action, reward, next_obs, terminated, truncated)
                for observer in self.observers:
                    observer.on_step(action, reward, next_obs, terminated, truncated, info)
                obs = next_obs
                episode_return += float(reward)
                episode_len += 1
                self.agent_steps += 1
                self.env_steps += self.action_repeat
                bar.update(self.action_repeat)
                if lines is not None:
                    lines.update(self.env_steps)
                if not (terminated or truncated) and self.stop_cuts_episode and stop_requested():
                    obs = None  # the loop's next turn checkpoints (between episodes now) and stops
                    self.episode += 1
                    self.logger.log("train", {"step": self.env_steps, "episode": self.episode,
                                              "episode_return": episode_return, "episode_length": episode_len,
                                              "cut_by_stop": True})
                elif terminated or truncated:
                    obs = None
                    self.episode += 1
                    duration = time.time() - episode_t0
                    record = {"step": self.env_steps, "episode": self.episode, "episode_return": episode_return,
                              "episode_length": episode_len, "duration_s": duration,
                              "fps": episode_len * self.action_repeat / max(duration, 1e-9)}
                    record.update(metrics.means())
                    self.logger.log("train", record)
                    bar.set_postfix(ret=f"{episode_return:.1f}", ep=self.episode)
                    if lines is not None:
                        lines.last_return = episode_return
                    if self.progress == "lines":
                        print(f"episode {self.episode}: return {episode_return:.3f} over {episode_len} steps, "
                              f"{record['fps']:.1f} steps/s, env step {self.env_steps}/{cfg.steps}", flush=True)
            self._evaluate()
            self._save()
            self._status("finished", f"finished: {self.env_steps} env steps, {self.episode} episodes, "
                                     f"{self.faults} fault(s) ridden through")
        except KeyboardInterrupt:
            print(f"{self.out_dir}: stopped at env step {self.env_steps}; {self._resume_hint()}", file=sys.stderr,
                  flush=True)
            self._status("stopped", f"stopped at env step {self.env_steps}; {self._resume_hint()}")
            raise
        except FaultLimitError as exc:
            self._status("fault", str(exc), action="fix the cause, then start the learner again: it resumes")
            raise
        finally:
            if previous_handlers is not None:
                restore_handlers(previous_handlers)
            self._lock.close()  # the kernel also drops it when the process dies, even by SIGKILL
            bar.close()
            self.logger.close()
            for observer in self.observers:
                observer.close()
            self.agent.close()
        return {"final_eval": self.eval_history[-1] if self.eval_history else None,
                "env_steps": self.env_steps, "episodes": self.episode,
                **({"faults": self.faults} if self.faults else {})}

    def _ride_through(self, fault: EnvFault, where: str, env: gym.Env | None = None) -> None:
        """An environment fault between or inside an episode (``where``: reset, step, or eval, whose episode is
        then run again): the episode is over (cut), the run is checkpointed (it is between episodes now, so the
        checkpoint resumes exactly), and after a backoff the loop retries with a reset. A fault that needs a person
        (``EnvFault.needs_operator``: a lost link, no power) or one past ``fault_retries`` in a row is handed to the
        env's ``hold_for_operator`` where it has one (the robot's env latches the arm's stop and waits for
        ``sslrl resume``), after which the run carries on; without one, past the limit the run stops with one
        line."""
        self._faults_in_a_row += 1
        self.faults += 1
        attempt, limit = self._faults_in_a_row, self.cfg.fault_retries
        message = (str(fault).strip().splitlines() or [type(fault).__name__])[0]
        needs_operator = bool(getattr(fault, "needs_operator", False))
        self.logger.log("faults", {"step": self.env_steps, "episode": self.episode, "where": where,
                                   "error": message, "in_a_row": attempt,
                                   **({"needs_operator": True} if needs_operator else {})})
        if self.env_steps > 0 and latest_step(self.out_dir) != self.env_steps:
            self._save()
        if stop_requested():  # asked to stop (a stack being stopped takes its nodes away): no hold, no retry
            return
        action = getattr(fault, "action", "") or "none: the run retries by itself"
        self._status("fault", f"{where} failed at env step {self.env_steps}: {message}", action=action,
                     in_a_row=attempt)
        if needs_operator or attempt > limit:
            try:  # searched through the wrappers (the robot's env is the innermost one)
                hold = (env or self.env).get_wrapper_attr("hold_for_operator")
            except AttributeError:
                hold = None
            if hold is not None:
                why = (f"{where} failed at env step {self.env_steps}: {message}" if needs_operator else
                       f"the environment's {where} failed {attempt} times in a row (last: {message})")
                todo = getattr(fault, "action", "") or "find and fix the cause"
                print(f"fault at env step {self.env_steps} ({where}): {why}; the run is checkpointed and the arm is "
                      f"held (stop latched): {todo}, then `sslrl resume`", file=sys.stderr, flush=True)
                t0 = time.monotonic()
                if hold(why, todo):
                    self.logger.log("faults", {"step": self.env_steps, "episode": self.episode, "where": where,
                                               "released_after_s": round(time.monotonic() - t0, 3)})
                    self._faults_in_a_row = 0  # a person acted: the retries start over
                    self._status("running", f"released after: {why}; retrying at env step {self.env_steps}")
                    return
        if attempt > limit:
            raise FaultLimitError(f"the environment's {where} failed {attempt} times in a row (last: {message}); "
                                  f"{self._resume_hint()}: fix the cause and continue with --resume")
        delay = min(self.cfg.fault_backoff_s * 2 ** (attempt - 1), 60.0)
        what = {"step": "the episode is cut", "eval": "the evaluation episode is run again"}.get(
            where, "no episode started")
        print(f"fault at env step {self.env_steps} ({where}): {message}; {what}, the run is checkpointed; "
              f"retrying in {delay:.1f} s ({attempt}/{limit})", file=sys.stderr, flush=True)
        self._status("retrying", f"retrying in {delay:.1f} s ({attempt}/{limit}) after: {message}",
                     retry_in_s=round(delay, 3), in_a_row=attempt)
        deadline = time.monotonic() + delay
        while time.monotonic() < deadline and not stop_requested():
            time.sleep(min(0.1, max(0.0, deadline - time.monotonic())))
        self._status("running", f"retrying the reset at env step {self.env_steps}")

    def _status(self, state: str, message: str, **values: Any) -> None:
        values = {"env_step": self.env_steps, "steps": self.cfg.steps, "faults": self.faults, **values}
        for hook in self.status_hooks:
            hook(state, message, values)

    def _episode_boundary(self) -> None:
        """Evaluate and checkpoint only between episodes: the state is then fully captured."""
        if self.env_steps >= self.next_eval and self.cfg.eval_every > 0 and self.env_steps > 0:
            self._evaluate()
            while self.next_eval <= self.env_steps:
                self.next_eval += self.cfg.eval_every
        if self.next_eval == 0:
            self.next_eval = self.cfg.first_eval or self.cfg.eval_every
        if self.env_steps >= self.next_checkpoint:
            self._save()
            while self.next_checkpoint <= self.env_steps:
                self.next_checkpoint += self.cfg.checkpoint_every
        elif 0 < self.cfg.checkpoint_every_s <= time.monotonic() - self._checkpoint_t and self.env_steps > 0:
            self._save()  # a kill -9 or a power cut loses at most checkpoint_every_s (and the episode in flight)

    def _evaluate(self) -> None:
        if self.eval_history and self.eval_history[-1]["step"] == self.env_steps:
            return
        returns: list[float] = []
        while len(returns) < self.cfg.eval_episodes:
            try:
                returns.append(self._eval_episode(first=not self.eval_history and not returns))
            except EnvFault as fault:  # ridden through like a training fault; the episode is run again, unscored
                self._ride_through(fault, "eval", self.eval_env)
                continue
            self._faults_in_a_row = 0  # only a complete episode counts as progress here
        record = {"step": self.env_steps, "episode": self.episode, "mean_return": float(np.mean(returns)),
                  "std_return": float(np.std(returns)), "returns": returns}
        self.eval_history.append(record)
        self.logger.log("eval", record)
        self.logger.flush()
        if self.progress == "lines":
            print(f"eval @ {self.env_steps}: mean return {record['mean_return']:.3f} over {len(returns)} episodes",
                  flush=True)
        elif self.progress:
            tqdm.write(f"eval @ {self.env_steps}: mean return {record['mean_return']:.1f} over {len(returns)} episodes")

    def _eval_episode(self, first: bool) -> float:
        """One whole evaluation episode's return (deterministic actions); an EnvFault propagates."""
        obs, _ = self.eval_env.reset(seed=self.cfg.seed + EVAL_SEED_OFFSET if first else None)
        done, total = False, 0.0
        while not done:
            action = self.agent.act(obs, self.agent_steps, eval_mode=True)
            obs, reward, terminated, truncated, _ = self.eval_env.step(action)
            total += float(reward)
            done = terminated or truncated
        return total

    # --- checkpoints ---------------------------------------------------------------------------------
    def _resume_hint(self) -> str:
        step = latest_step(self.out_dir)
        if step is None:
            return "no checkpoint was written yet: the run starts over"
        return f"it resumes from its checkpoint at env step {step}"

    def _remove_leftovers(self) -> None:
        import shutil

        for name in FRESH_START_LEFTOVERS:
            path = self.out_dir / name
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            elif path.exists() or path.is_symlink():
                path.unlink()

    def _truncate_logs(self) -> None:
        """Cut the logs back to what they held at the checkpoint (old checkpoints: by step)."""
        from sslrl_core.logger import truncate_jsonl

        for name in LOGS:
            path = self.out_dir / name
            if not path.exists():
                continue
            offset = None if self._log_offsets is None else self._log_offsets.get(name, 0)
            if offset is None:
                truncate_jsonl(path, self.env_steps)
            elif path.stat().st_size >= offset:
                with open(path, "r+b") as fh:
                    fh.truncate(offset)
            else:
                raise CheckpointError(f"{path}: {path.stat().st_size} bytes, shorter than the {offset} bytes it "
                                      "held at the checkpoint; the log was replaced or truncated")

    def _save(self) -> None:
        self.logger.flush()
        offsets = {name: (self.out_dir / name).stat().st_size if (self.out_dir / name).exists() else 0
                   for name in LOGS}
        state = {
            "format": 2, "agent": self.agent.state_dict(),
            "counters": {"env_steps": self.env_steps, "agent_steps": self.agent_steps, "episode": self.episode,
                         "next_eval": self.next_eval, "next_checkpoint": self.next_checkpoint,
                         "replay_transitions": self.replay.transitions_written, "learn_from": self.learn_from},
            "log_offsets": offsets,
            "rng": to_plain(self.rng.bit_generator.state), "torch_rng": torch.get_rng_state(),
            "env": _env_state(self.env), "eval_env": _env_state(self.eval_env),
            "eval_history": json.dumps(self.eval_history),
            "config": json.dumps({"train": asdict(self.cfg), "agent": asdict(self.agent_cfg)}),
        }
        if torch.cuda.is_available():
            state["cuda_rng"] = torch.cuda.get_rng_state_all()
        writers = {STATE: state_writer(state)}
        if self.cfg.save_buffer:
            writers[REPLAY] = self.replay.save
        write_checkpoint(self.out_dir, self.env_steps, writers)
        self._checkpoint_t = time.monotonic()

    def _load(self) -> None:
        # the latest checkpoint, verified; an old-format run's checkpoint.pt and replay.npz side by side, unverified
        _state_file, state, replay_path = checkpoint_files(self.out_dir)
        try:
            saved = json.loads(state["config"])
            counters = state["counters"]
        except (KeyError, TypeError, ValueError):
            raise CheckpointError(f"{self.out_dir}: the checkpoint is not a training run's checkpoint") from None
        mine = {"train": asdict(self.cfg), "agent": asdict(self.agent_cfg)}
        differ = config_differences(saved["agent"], mine["agent"], "agent ")
        differ += [f"train option {key} was {saved['train'][key]!r}, given {mine['train'][key]!r}"
                   for key in ("env", "seed", "image_size", "frame_stack", "action_repeat", "replay_capacity")
                   if saved["train"][key] != mine["train"][key]]
        if differ:
            more = f" (and {len(differ) - 3} more)" if len(differ) > 3 else ""
            raise ValueError(f"cannot resume {self.out_dir}: {'; '.join(differ[:3])}{more}; leave those options out "
                             "to resume with the run's saved config.yaml")
        self.agent.load_state_dict(state["agent"])
        self.env_steps = counters["env_steps"]
        self.agent_steps = counters["agent_steps"]
        self.episode = counters["episode"]
        self.next_eval = counters["next_eval"]
        self.next_checkpoint = counters["next_checkpoint"]
        self.learn_from = counters.get("learn_from", 0)
        self._log_offsets = state.get("log_offsets")
        if self.cfg.save_buffer and replay_path is not None:
            self.replay = self._read_replay(replay_path)
            if self.replay.transitions_written != counters["replay_transitions"]:
                raise CheckpointError(f"{replay_path} does not match the checkpoint "
                                      f"({self.replay.transitions_written} vs {counters['replay_transitions']} "
                                      "transitions)")
        else:  # saved without a buffer (or resumed with --no-buffer): refill it before learning again
            self.learn_from = self.agent_steps + self.cfg.seed_steps
            print(f"{self.out_dir}: resuming without a replay buffer (--no-buffer): {self.cfg.seed_steps} new seed "
                  "steps (random actions, no updates) refill it first; this resume is not exact",
                  file=sys.stderr, flush=True)
        self.rng.bit_generator.state = from_plain(state["rng"])
        torch.set_rng_state(state["torch_rng"])
        if "cuda_rng" in state and torch.cuda.is_available():
            torch.cuda.set_rng_state_all(state["cuda_rng"])
        _load_env_state(self.env, state["env"])
        _load_env_state(self.eval_env, state["eval_env"])
        self.eval_history = json.loads(state["eval_history"])

    def _read_replay(self, path: Path):
        import zipfile
        import zlib

        try:
            return self.agent.load_replay(path)
        except (zipfile.BadZipFile, EOFError, zlib.error, KeyError, OSError, ValueError) as exc:
            detail = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            raise CheckpointError(f"{path}: not a readable replay buffer ({detail})") from None
