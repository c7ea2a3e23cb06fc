"""The learner host's half of the remote-local split: take the actor's items into the replay buffer (each once,
in order), update the agent, send the actor network's weights back at most every ``policy_period_s``, ask for
evaluations, checkpoint the whole run here (agent, optimisers, replay, counters, the inbox's place in the stream).

The updates keep the paper's ratio: after ``seed_steps`` transitions, at most ``max_updates_per_step`` updates
per transition received, as fast as the host allows (a learner that falls behind catches up; one that is ahead
waits for transitions). Acknowledgements name the last item applied, so a checkpoint taken at a stop holds
everything the actor may have dropped; a kill loses what arrived since the last checkpoint, as a local run does
(the inbox then restarts at the next reset).
"""

from __future__ import annotations

import json
import sys
import threading
import time
from collections import deque
from dataclasses import asdict
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
import yaml

from sslrl_core.agents import build_agent
from sslrl_core.checkpoint import (
    REPLAY,
    STATE,
    CheckpointError,
    clean_checkpoints,
    from_plain,
    has_checkpoint,
    state_writer,
    to_plain,
    write_checkpoint,
)
from sslrl_core.config import AgentConfig, TrainConfig, validate_agent_bounds, validate_train_config
from sslrl_core.logger import RunLogger, truncate_jsonl
from sslrl_core.metrics import MetricMeans
from sslrl_core.remote.protocol import Inbox, Item, Policy, decode_item, encode_ack, encode_policy
from sslrl_core.remote.wire import WireError
from sslrl_core.run import CONFIG, checkpoint_files
from sslrl_core.stop import install_stop_handler, restore_handlers, stop_requested
from sslrl_core.workspace import LOGS, _lock_run, config_differences, resolve_device

FORMAT = "remote-local-1"
ACK_PERIOD_S = 0.5
FINISH_FLUSH_S = 30.0
"""How long the finished learner waits for the robot host to have its last word (a slow link: seconds)."""
"""Acknowledgements go out on every receipt and at least this often (a lost one is repeated)."""


class LearnerLink(Protocol):
    """The transport (``ros_nodes.split_link.RosLearnerLink``)."""

    def receive(self, timeout_s: float) -> list[bytes]:
        """The items received since the last call, waiting up to ``timeout_s`` for the first."""

    def publish_policy(self, data: bytes) -> None: ...

    def acknowledge(self, data: bytes) -> None: ...

    def flush(self, timeout_s: float) -> bool:
        """Wait until the robot host has everything published (True), for up to ``timeout_s``."""


class RemoteLearner:
    def __init__(self, train_cfg: TrainConfig, agent_cfg: AgentConfig, link: LearnerLink, out_dir: str | Path, *,
                 obs_space, action_space, resume: bool = False, max_updates_per_step: float = 1.0,
                 policy_period_s: float = 2.0, policy_dtype: str = "float16", progress: bool = True) -> None:
        validate_train_config(train_cfg)
        validate_agent_bounds(agent_cfg)
        if max_updates_per_step <= 0:
            raise ValueError("max_updates_per_step must be > 0")
        self.cfg, self.agent_cfg, self.link = train_cfg, agent_cfg, link
        self.out_dir = Path(out_dir)
        if has_checkpoint(self.out_dir) and not resume:
            raise FileExistsError(f"{self.out_dir} already holds a run; resume it or choose another out")
        self.max_updates_per_step = max_updates_per_step
        self.policy_period_s = policy_period_s
        self.policy_dtype = policy_dtype
        self.progress = progress
        self.status_hooks: list = []
        if train_cfg.num_threads is not None:
            torch.set_num_threads(train_cfg.num_threads)
        torch.manual_seed(train_cfg.seed)
        self.device = resolve_device(train_cfg.device)
        self._lock = _lock_run(self.out_dir)
        clean_checkpoints(self.out_dir)
        self.obs_shape = tuple(obs_space.shape)
        self.action_dim = int(np.prod(action_space.shape))
        self.agent = build_agent(agent_cfg, obs_space, action_space, self.device, frame_stack=1, seed=train_cfg.seed)
        self.replay = self.agent.make_replay(train_cfg.replay_capacity)
        self.rng = np.random.default_rng(train_cfg.seed)
        self.inbox = Inbox()
        self.env_steps = self.updates = self.episode = self.eval_id = 0
        self.next_eval = train_cfg.first_eval or train_cfg.eval_every
        self.next_checkpoint = train_cfg.checkpoint_every
        self.eval_history: list[dict[str, Any]] = []
        self.eval_request: dict[str, Any] | None = None
        self.episode_return, self.episode_len = 0.0, 0
        self.rejected = 0
        self._offsets: dict[str, int] | None = None
        if resume:
            self._load()
        else:
            self.out_dir.mkdir(parents=True, exist_ok=True)
            for name in LOGS:
                (self.out_dir / name).unlink(missing_ok=True)
            env = {"name": train_cfg.env, "obs_shape": list(self.obs_shape), "frame_stack": 1, "action_repeat": 1,
                   "action_space": {"kind": "box", "shape": [self.action_dim]}}
            (self.out_dir / CONFIG).write_text(yaml.safe_dump(
                {"train": asdict(train_cfg), "agent": asdict(agent_cfg), "env": env, "split": "remote-local"},
                sort_keys=False))
        self.logger = RunLogger(self.out_dir)
        self.metrics = MetricMeans()
        self._policy_t = -float("inf")
        self._policy_version_sent = -1
        self._checkpoint_t = time.monotonic()
        self._ack_t = 0.0
        self.policy_bytes = 0
        self._stream = threading.Condition()
        """Guards the inbox, the admitted items and the acknowledgements (the receiver thread's state)."""
        self._admitted: deque[Item] = deque()
        self._steps_admitted = self.env_steps
        self._closing = threading.Event()
        self._receiver = threading.Thread(target=self._receive_loop, name="remote-learner-receiver", daemon=True)

    # --- what the actor is told ----------------------------------------------------------------------
    @property
    def learning(self) -> bool:
        return self.env_steps >= self.cfg.seed_steps and len(self.replay) > 0

    def _run_header(self) -> dict[str, Any]:
        return {"agent": asdict(self.agent_cfg), "obs_shape": list(self.obs_shape), "action_dim": self.action_dim,
                "frame_stack": 1, "seed": self.cfg.seed, "steps": self.cfg.steps}

    def _publish_policy(self, finished: bool = False) -> None:
        weights = None
        if self.updates > 0 and not finished:  # the last word is small: it must arrive before this host goes
            weights = {k: v.detach().cpu().numpy() for k, v in self.agent.actor.state_dict().items()}
        data = encode_policy(Policy(run=self._run_header(), version=self.updates, env_steps=self.env_steps,
                                    finished=finished, eval_request=self.eval_request, weights=weights),
                             self.policy_dtype)
        self.link.publish_policy(data)
        self.policy_bytes += len(data)
        self._policy_t = time.monotonic()
        self._policy_version_sent = self.updates

    def _acknowledge(self) -> None:
        """(Holding ``_stream``.) The last item admitted, and the env steps admitted with it."""
        self._ack_t = time.monotonic()
        self.link.acknowledge(encode_ack(self.inbox.incarnation, self.inbox.last_seq,
                                         {"env_steps": self._steps_admitted, "updates": self.updates,
                                          "gap": self.inbox.gap}))

    # --- the stream -----------------------------------------------------------------------------------
    def _receive_loop(self) -> None:
        """The receiver thread: admit each item (in order, once), queue it for the loop and acknowledge at once,
        so that slow updates never make the actor send its items again."""
        while not self._closing.is_set():
            received = self.link.receive(0.1)
            with self._stream:
                for data in received:
                    self._admit(data)
                if received or time.monotonic() - self._ack_t >= ACK_PERIOD_S:
                    self._acknowledge()  # duplicates too: the ack that answered them may have been lost
                if received:
                    self._stream.notify_all()

    def _admit(self, data: bytes) -> None:
        try:
            item = decode_item(data)
        except WireError as exc:
            self.rejected += 1
            print(f"learner: dropped a corrupt item from the robot host: {exc}", file=sys.stderr, flush=True)
            return
        for ready in self.inbox.accept(item):
            self._admitted.append(ready)
            self._steps_admitted += ready.kind == "step"

    def _take_admitted(self, wait_s: float) -> list[Item]:
        """The items admitted since the last call, waiting up to ``wait_s`` for one."""
        with self._stream:
            if not self._admitted and wait_s > 0:
                self._stream.wait(wait_s)
            items = list(self._admitted)
            self._admitted.clear()
        return items

    def _apply(self, item: Item) -> None:
        if item.kind == "reset":
            if self.episode_len:
                self._end_episode(cut="a new episode began before this one ended")
            self.replay.add_reset(np.asarray(item.obs))
        elif item.kind == "step":
            self.replay.add(np.asarray(item.action), item.reward, np.asarray(item.obs), item.terminated,
                            item.truncated)
            self.env_steps += 1
            self.episode_return += item.reward
            self.episode_len += 1
            if item.terminated or item.truncated:
                self._end_episode()
        elif item.kind == "cut":
            if self.episode_len:
                self._end_episode(cut=str(item.info.get("reason", "")), why=str(item.info.get("why", "fault")))
        elif item.kind == "eval":
            self._take_eval(item)

    def _end_episode(self, cut: str = "", why: str = "fault") -> None:
        """Log the episode that ended (``cut``: why it ended early; ``why``: fault, stop or end of the run)."""
        self.episode += 1
        record = {"step": self.env_steps, "episode": self.episode, "episode_return": self.episode_return,
                  "episode_length": self.episode_len, "updates": self.updates, **self.metrics.means()}
        if cut:
            record[f"cut_by_{why}"] = True
            if why == "fault":
                self.logger.log("faults", {"step": self.env_steps, "episode": self.episode, "where": "step",
                                           "error": cut})
        self.logger.log("train", record)
        if self.progress:
            print(f"episode {self.episode}: return {self.episode_return:.3f} over {self.episode_len} steps"
                  f"{' (cut: ' + cut + ')' if cut else ''}, env step {self.env_steps}/{self.cfg.steps}, "
                  f"{self.updates} updates", flush=True)
        self.episode_return, self.episode_len = 0.0, 0
        if self.cfg.eval_every > 0 and self.env_steps >= self.next_eval and self.env_steps < self.cfg.steps:
            self._request_eval()
            while self.next_eval <= self.env_steps:
                self.next_eval += self.cfg.eval_every

    def _request_eval(self) -> None:
        self.eval_id += 1
        self.eval_request = {"id": self.eval_id, "step": self.env_steps, "episodes": self.cfg.eval_episodes}
        self._publish_policy()  # with the newest weights: the evaluation scores them

    def _take_eval(self, item: Item) -> None:
        request = self.eval_request
        if request is None or int(item.info.get("id", -1)) != request["id"] or (
                self.eval_history and self.eval_history[-1]["request"] == request["id"]):
            return  # an answer to an older request (a restarted actor): already logged
        returns = [float(r) for r in item.info.get("returns", [])]
        record = {"step": request["step"], "episode": self.episode, "mean_return": float(np.mean(returns)),
                  "std_return": float(np.std(returns)), "returns": returns, "request": request["id"],
                  "policy_version": int(item.info.get("policy_version", -1)), "received_at_step": self.env_steps}
        self.eval_history.append(record)
        self.logger.log("eval", record)
        print(f"eval @ {request['step']}: mean return {record['mean_return']:.3f} over {len(returns)} episodes "
              f"(policy v{record['policy_version']})", flush=True)

    # --- the loop -------------------------------------------------------------------------------------
    def _status(self, state: str, message: str, **values: Any) -> None:
        values = {"env_step": self.env_steps, "steps": self.cfg.steps, "updates": self.updates, **values}
        for hook in self.status_hooks:
            hook(state, message, values)

    def _may_update(self) -> bool:
        allowed = (self.env_steps - self.cfg.seed_steps + 1) * self.max_updates_per_step
        return self.learning and self.updates < allowed

    def train(self) -> dict[str, Any]:
        previous = install_stop_handler() if threading.current_thread() is threading.main_thread() else None
        final_asked = False
        try:
            self._publish_policy()
            self._receiver.start()
            self._status("running", f"learning from the robot host's actor, env step {self.env_steps} of "
                                    f"{self.cfg.steps}")
            while True:
                if stop_requested():
                    self._save()
                    raise KeyboardInterrupt
                for item in self._take_admitted(0.0 if self._may_update() else 0.1):
                    self._apply(item)
                if self._may_update():
                    self.metrics.add(self.agent.train_step(self.replay, self.rng, self.env_steps))
                    self.updates += 1
                if self.updates != self._policy_version_sent and \
                        time.monotonic() - self._policy_t >= self.policy_period_s:
                    self._publish_policy()
                if self.env_steps >= self.cfg.steps:
                    if not final_asked:
                        final_asked = True
                        if self.cfg.eval_episodes > 0:
                            self._request_eval()
                    if self.cfg.eval_episodes <= 0 or (self.eval_history and
                                                       self.eval_history[-1]["request"] == self.eval_id):
                        break
                    continue
                if self.env_steps >= self.next_checkpoint or (
                        0 < self.cfg.checkpoint_every_s <= time.monotonic() - self._checkpoint_t and self.env_steps):
                    self._save()
                    while self.next_checkpoint <= self.env_steps:
                        self.next_checkpoint += self.cfg.checkpoint_every
            self._save()
            self._publish_policy(finished=True)
            if not self.link.flush(FINISH_FLUSH_S):
                print(f"learner: the robot host did not confirm the run's end within {FINISH_FLUSH_S:g} s; its actor "
                      "stops when it hears it (or with its stack)", file=sys.stderr, flush=True)
            self._status("finished", f"finished: {self.env_steps} env steps, {self.episode} episodes, "
                                     f"{self.updates} updates")
        except KeyboardInterrupt:
            print(f"{self.out_dir}: stopped at env step {self.env_steps}; it resumes from its checkpoint",
                  file=sys.stderr, flush=True)
            self._status("stopped", f"stopped at env step {self.env_steps}")
            raise
        finally:
            self._closing.set()
            if self._receiver.is_alive():
                self._receiver.join(timeout=5.0)
            if previous is not None:
                restore_handlers(previous)
            self._lock.close()
            self.logger.close()
        return {"final_eval": self.eval_history[-1] if self.eval_history else None, "env_steps": self.env_steps,
                "episodes": self.episode, "updates": self.updates, "duplicates": self.inbox.duplicates,
                "dropped": self.inbox.dropped, "rejected": self.rejected, "policy_bytes": self.policy_bytes}

    # --- checkpoints ----------------------------------------------------------------------------------
    def _save(self) -> None:
        """Everything admitted is applied first, and the receiver waits meanwhile: the checkpoint's place in the
        stream is exactly what its replay buffer holds."""
        with self._stream:
            for item in self._admitted:
                self._apply(item)
            self._admitted.clear()
            self._write_checkpoint()

    def _write_checkpoint(self) -> None:
        self.logger.flush()
        offsets = {n: (self.out_dir / n).stat().st_size if (self.out_dir / n).exists() else 0 for n in LOGS}
        state = {
            "format": FORMAT, "agent": self.agent.state_dict(),
            "counters": {"env_steps": self.env_steps, "agent_steps": self.env_steps, "episode": self.episode,
                         "updates": self.updates, "next_eval": self.next_eval, "eval_id": self.eval_id,
                         "next_checkpoint": self.next_checkpoint, "replay_transitions": self.replay.transitions_written,
                         "episode_return": self.episode_return, "episode_len": self.episode_len},
            "inbox": self.inbox.state_dict(), "eval_request": json.dumps(self.eval_request),
            "log_offsets": offsets, "rng": to_plain(self.rng.bit_generator.state), "torch_rng": torch.get_rng_state(),
            "eval_history": json.dumps(self.eval_history),
            "config": json.dumps({"train": asdict(self.cfg), "agent": asdict(self.agent_cfg)}),
        }
        write_checkpoint(self.out_dir, self.env_steps, {STATE: state_writer(state), REPLAY: self.replay.save})
        self._checkpoint_t = time.monotonic()

    def _load(self) -> None:
        _, state, replay_path = checkpoint_files(self.out_dir)
        if state.get("format") != FORMAT:
            raise CheckpointError(f"{self.out_dir}: not a remote-local learner's checkpoint (a local run's? resume "
                                  "it with the mode it was started with)")
        saved = json.loads(state["config"])
        differ = config_differences(saved["agent"], asdict(self.agent_cfg), "agent ")
        if differ:
            raise ValueError(f"cannot resume {self.out_dir}: {'; '.join(differ[:3])}")
        self.agent.load_state_dict(state["agent"])
        c = state["counters"]
        self.env_steps, self.episode, self.updates = c["env_steps"], c["episode"], c["updates"]
        self.next_eval, self.eval_id, self.next_checkpoint = c["next_eval"], c["eval_id"], c["next_checkpoint"]
        self.episode_return, self.episode_len = c["episode_return"], c["episode_len"]
        if replay_path is None:
            raise CheckpointError(f"{self.out_dir}: the checkpoint has no replay buffer")
        self.replay = self.agent.load_replay(replay_path)
        if self.replay.transitions_written != c["replay_transitions"]:
            raise CheckpointError(f"{replay_path} does not match the checkpoint")
        self.inbox.load_state_dict(state["inbox"])
        self.eval_request = json.loads(state["eval_request"])
        self.eval_history = json.loads(state["eval_history"])
        self.rng.bit_generator.state = from_plain(state["rng"])
        torch.set_rng_state(state["torch_rng"])
        for name, offset in state["log_offsets"].items():  # the logs as they were at the checkpoint
            path = self.out_dir / name
            if path.exists() and path.stat().st_size >= offset:
                with open(path, "r+b") as fh:
                    fh.truncate(offset)
            elif path.exists():
                truncate_jsonl(path, self.env_steps)
        print(f"{self.out_dir}: resuming at env step {self.env_steps} ({self.updates} updates); the robot host's "
              f"items after its item {self.inbox.last_seq} are taken next", flush=True)
