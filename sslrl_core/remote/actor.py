"""The robot host's half of the remote-local split: act on the env from a copy of the policy, stream every item
to the learner host, never wait for the link inside an episode.

Before its first step the actor waits for the learner's first policy message (it carries the run's agent
configuration); from then on the link only changes *which* weights act: a step never waits for the learner, a
new policy is loaded between steps, and items queue in the ``Outbox`` while the link is down. Only a full outbox
(``outbox_steps`` unacknowledged items, about ``outbox_steps`` / the control rate seconds of a lost link) makes
the actor wait, between two steps, the arm still. Seed steps act uniformly until the learner's first weights
arrive. Evaluations run when the learner asks (``Policy.eval_request``), at the next episode boundary.
"""

from __future__ import annotations

import sys
import threading
import time
import uuid
from collections import deque
from typing import Any, Protocol

import gymnasium as gym
import numpy as np
import torch

from sslrl_core.config import AgentConfig, from_dict
from sslrl_core.errors import EnvFault, FaultLimitError
from sslrl_core.remote.protocol import Item, Outbox, Policy
from sslrl_core.sac import SACAgent
from sslrl_core.stop import install_stop_handler, restore_handlers, stop_requested


class ActorLink(Protocol):
    """The transport (``ros_nodes.split_link.RosActorLink``); every method returns at once."""

    def send(self, data: bytes) -> None: ...

    def latest_policy(self) -> Policy | None:
        """The newest policy received (None before the first)."""

    def take_acks(self) -> list[dict[str, Any]]:
        """The acknowledgements received since the last call."""


class RemoteActor:
    def __init__(self, env: gym.Env, link: ActorLink, *, seed: int = 0, outbox_steps: int = 1000,
                 resend_s: float = 1.0, fault_retries: int = 5, fault_backoff_s: float = 1.0,
                 policy_wait_s: float = 0.0, progress: bool = True) -> None:
        self.env = env
        self.link = link
        self.incarnation = uuid.uuid4().hex[:12]
        self.outbox = Outbox(self.incarnation, outbox_steps, resend_s)
        self.rng = np.random.default_rng(seed)
        self.fault_retries = fault_retries
        self.fault_backoff_s = fault_backoff_s
        self.policy_wait_s = policy_wait_s
        """How long to wait for the learner's first policy (0: as long as it takes)."""
        self.progress = progress
        self.status_hooks: list = []
        self.agent: SACAgent | None = None
        self.policy: Policy | None = None
        self.policy_version = -1
        self.learner_env_steps = 0
        self._unacked_steps: deque[int] = deque()
        self.evals_done = 0
        self.stats = {"steps": 0, "episodes": 0, "cut": 0, "faults": 0, "policy_loads": 0, "outbox_waits": 0,
                      "eval_episodes": 0}
        self._faults_in_a_row = 0

    # --- the link ------------------------------------------------------------------------------------
    def _put(self, item: Item) -> None:
        data = self.outbox.put(item)
        if item.kind == "step":
            self._unacked_steps.append(item.seq)
        self.link.send(data)

    def _service(self) -> None:
        """Acks, resends and a newer policy: between steps only."""
        gap = False
        for ack in self.link.take_acks():
            self.outbox.ack(str(ack["incarnation"]), int(ack["seq"]))
            if ack["incarnation"] == self.incarnation:
                while self._unacked_steps and self._unacked_steps[0] <= int(ack["seq"]):
                    self._unacked_steps.popleft()
                self.learner_env_steps = int(ack.get("env_steps", self.learner_env_steps))
                gap = bool(ack.get("gap", False))  # the newest ack's word
        for data in (self.outbox.resend_gap() if gap else []) + self.outbox.resend_due():
            self.link.send(data)
        policy = self.link.latest_policy()
        if policy is not None and policy is not self.policy:
            self.policy = policy
            if policy.weights is not None and policy.version != self.policy_version and self.agent is not None:
                self._load_weights(policy)

    def _load_weights(self, policy: Policy) -> None:
        own = self.agent.actor.state_dict()
        if set(own) != set(policy.weights):
            raise ValueError(f"the learner's policy has weights {sorted(set(policy.weights) ^ set(own))[:3]} that "
                             "the actor's network does not (or lacks them): both hosts must run the same version")
        self.agent.actor.load_state_dict({k: torch.from_numpy(np.array(v, dtype=np.float32))
                                          for k, v in policy.weights.items()})
        self.policy_version = policy.version
        self.stats["policy_loads"] += 1

    @property
    def remaining_steps(self) -> int:
        steps = int(self.policy.run["steps"]) if self.policy else 0
        return steps - self.env_step

    @property
    def env_step(self) -> int:
        """The run's env steps: those the learner has stored plus those still on their way."""
        return self.learner_env_steps + len(self._unacked_steps)

    def _status(self, state: str, message: str, **values: Any) -> None:
        values = {"env_step": self.env_step, "policy_version": self.policy_version,
                  "unacknowledged": len(self.outbox), "faults": self.stats["faults"], **values}
        for hook in self.status_hooks:
            hook(state, message, values)

    def _wait(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not stop_requested():
            self._service()
            time.sleep(min(0.05, max(0.0, deadline - time.monotonic())))

    # --- start ---------------------------------------------------------------------------------------
    def _first_policy(self) -> None:
        t0 = time.monotonic()
        said = 0.0
        while (policy := self.link.latest_policy()) is None:
            waited = time.monotonic() - t0
            if stop_requested():
                raise KeyboardInterrupt
            if self.policy_wait_s and waited > self.policy_wait_s:
                raise TimeoutError(f"no policy from the learner host in {self.policy_wait_s:g} s: start its side "
                                   "(`sslrl up STACK --role learner --robot-host HOST --split remote-local`)")
            if waited - said >= 10.0:
                said = waited
                print(f"actor: waiting for the learner host's first policy ({waited:.0f} s)", flush=True)
            time.sleep(0.05)
        run = policy.run
        obs_shape = tuple(self.env.observation_space.shape)
        action_dim = int(np.prod(self.env.action_space.shape))
        if tuple(run["obs_shape"]) != obs_shape or int(run["action_dim"]) != action_dim:
            raise ValueError(f"the learner expects observations {tuple(run['obs_shape'])} and {run['action_dim']} "
                             f"actions, this robot gives {obs_shape} and {action_dim}: set the same image_size on "
                             "both hosts")
        cfg = from_dict(AgentConfig, run["agent"], "the learner's agent")
        self.agent = SACAgent(cfg, obs_shape, action_dim, "cpu", num_frames=int(run.get("frame_stack", 1)),
                              seed=int(run.get("seed", 0)))
        self.policy = None  # _service takes it (and its weights, if any) as new
        self.learner_env_steps = policy.env_steps
        self._service()

    # --- the loop ------------------------------------------------------------------------------------
    def run(self) -> dict[str, Any]:
        previous = install_stop_handler() if threading.current_thread() is threading.main_thread() else None
        obs = None
        try:
            self._first_policy()
            print(f"actor: the learner's policy arrived ({self.policy.run['agent'].get('name', '?')}, "
                  f"{self.remaining_steps} steps to go)", flush=True)
            self._status("running", f"acting from env step {self.learner_env_steps}")
            episode_return, episode_len = 0.0, 0
            while True:
                self._service()
                if stop_requested():
                    if obs is not None:
                        self._put(Item("cut", info={"why": "stop", "reason": "stopped"}))
                    raise KeyboardInterrupt
                if self.policy.finished:
                    break
                if obs is None:
                    self._maybe_evaluate()
                    if self.remaining_steps <= 0:  # every step sent: wait for the learner's final word
                        self._wait(0.2)
                        continue
                    obs = self._reset()
                    if obs is None:
                        continue
                    episode_return, episode_len = 0.0, 0
                if self.remaining_steps <= 0:  # the run's last step was sent inside this episode
                    self._put(Item("cut", info={"why": "end", "reason": "the run's steps are done"}))
                    obs = None
                    continue
                if self.outbox.full:
                    self._wait_for_room()
                    continue
                action = self._action(obs)
                try:
                    next_obs, reward, terminated, truncated, info = self.env.step(action)
                except EnvFault as fault:
                    self._put(Item("cut", info={"why": "fault", "reason": (str(fault).splitlines() or ["fault"])[0]}))
                    self.stats["cut"] += 1
                    obs = None
                    self._ride_through(fault, "step")
                    continue
                self._faults_in_a_row = 0
                self._put(Item("step", obs=np.asarray(next_obs), action=np.asarray(action, np.float32),
                               reward=float(reward), terminated=bool(terminated), truncated=bool(truncated)))
                self.stats["steps"] += 1
                episode_return += float(reward)
                episode_len += 1
                obs = next_obs
                if terminated or truncated:
                    obs = None
                    self.stats["episodes"] += 1
                    if self.progress:
                        print(f"actor: episode {self.stats['episodes']}: return {episode_return:.3f} over "
                              f"{episode_len} steps, policy v{self.policy_version}, {len(self.outbox)} "
                              "unacknowledged", flush=True)
            self._status("finished", f"finished: the learner has {self.learner_env_steps} env steps")
        except KeyboardInterrupt:
            self._flush(5.0)
            self._status("stopped", f"stopped; {len(self.outbox)} item(s) unacknowledged")
            raise
        finally:
            if previous is not None:
                restore_handlers(previous)
        return {"actor": self.stats, "resent": self.outbox.resent, "unacknowledged": len(self.outbox),
                "policy_version": self.policy_version}

    def _action(self, obs: np.ndarray, eval_mode: bool = False) -> np.ndarray:
        if self.policy_version < 0:  # no weights yet: the seed steps' uniform actions
            return self.agent.random_action(self.rng)
        step = self.env_step
        return self.agent.act(obs, step, eval_mode=eval_mode)

    def _reset(self) -> np.ndarray | None:
        try:
            obs, _ = self.env.reset()
        except EnvFault as fault:
            self._ride_through(fault, "reset")
            return None
        self._put(Item("reset", obs=np.asarray(obs)))
        return obs

    def _wait_for_room(self) -> None:
        self.stats["outbox_waits"] += 1
        self._status("paused", f"the learner host has not acknowledged {len(self.outbox)} items: waiting for the "
                               "link, the arm still", action="check the link to the learner host")
        print(f"actor: {len(self.outbox)} items unacknowledged (the outbox is full): waiting for the learner host",
              file=sys.stderr, flush=True)
        while self.outbox.full and not stop_requested():
            self._wait(0.2)
        if not stop_requested():
            self._status("running", "the learner host acknowledged again")

    def _maybe_evaluate(self) -> None:
        request = self.policy.eval_request
        if not request or int(request["id"]) <= self.evals_done:
            return
        returns: list[float] = []
        while len(returns) < int(request["episodes"]) and not stop_requested():
            try:
                returns.append(self._eval_episode())
                self.stats["eval_episodes"] += 1
            except EnvFault as fault:
                self._ride_through(fault, "eval")
        if stop_requested():
            return
        self.evals_done = int(request["id"])
        self._put(Item("eval", info={"id": self.evals_done, "returns": returns,
                                     "policy_version": self.policy_version}))
        print(f"actor: evaluation {self.evals_done} (learner step {request['step']}): mean return "
              f"{float(np.mean(returns)):.3f} over {len(returns)} episodes, policy v{self.policy_version}", flush=True)

    def _eval_episode(self) -> float:
        obs, _ = self.env.reset()
        done, total = False, 0.0
        while not done:
            obs, reward, terminated, truncated, _ = self.env.step(self._action(obs, eval_mode=True))
            total += float(reward)
            done = terminated or truncated
            self._service()
        return total

    def _ride_through(self, fault: EnvFault, where: str) -> None:
        """As the workspace does: a fault that needs a person (or too many in a row) holds the arm for
        ``sslrl resume``; others are retried after a backoff that grows."""
        self.stats["faults"] += 1
        self._faults_in_a_row += 1
        message = (str(fault).strip().splitlines() or [type(fault).__name__])[0]
        action = getattr(fault, "action", "") or "none: the actor retries by itself"
        self._status("fault", f"{where} failed: {message}", action=action, in_a_row=self._faults_in_a_row)
        if stop_requested():
            return
        if getattr(fault, "needs_operator", False) or self._faults_in_a_row > self.fault_retries:
            hold = getattr(self.env.unwrapped, "hold_for_operator", None)
            if hold is not None and hold(f"{where} failed: {message}", action):
                self._faults_in_a_row = 0
                self._status("running", f"released after: {message}")
                return
            if self._faults_in_a_row > self.fault_retries:
                raise FaultLimitError(f"the robot's {where} failed {self._faults_in_a_row} times in a row (last: "
                                      f"{message})")
        delay = min(self.fault_backoff_s * 2 ** (self._faults_in_a_row - 1), 60.0)
        print(f"actor: {where} failed: {message}; retrying in {delay:.1f} s", file=sys.stderr, flush=True)
        self._status("retrying", f"retrying in {delay:.1f} s after: {message}", retry_in_s=round(delay, 3))
        self._wait(delay)

    def _flush(self, timeout_s: float) -> None:
        """Give the learner host the items still unacknowledged, for up to ``timeout_s``."""
        deadline = time.monotonic() + timeout_s
        while len(self.outbox) and time.monotonic() < deadline:
            self._service()
            time.sleep(0.05)
