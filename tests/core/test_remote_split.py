"""The remote-local split without ROS: the wire format, the exactly-once stream, and the actor and learner loops
joined by an in-memory link that loses, duplicates and cuts like a bad network."""

from __future__ import annotations

import threading
import time

import gymnasium as gym
import numpy as np
import pytest

from sslrl_core.config import TrainConfig
from sslrl_core.logger import read_jsonl
from sslrl_core.remote.actor import RemoteActor
from sslrl_core.remote.learner import RemoteLearner
from sslrl_core.remote.memory_link import MemoryLink
from sslrl_core.remote.protocol import Inbox, Item, Outbox, Policy, decode_item, decode_policy, encode_policy
from sslrl_core.remote.wire import WireError, pack, unpack
from sslrl_core.stop import _StopRequest
from tests.core.helpers import tiny_agent_config


def test_the_wire_round_trips_arrays_and_names_what_is_wrong_with_bad_bytes():
    obs = np.arange(6 * 4 * 4, dtype=np.uint8).reshape(6, 4, 4)
    data = pack({"kind": "step", "n": 3}, {"obs": obs, "a": np.array([0.5, -1.0], np.float32)})
    header, arrays = unpack(data)
    assert header == {"kind": "step", "n": 3}
    np.testing.assert_array_equal(arrays["obs"], obs)
    assert arrays["a"].dtype == np.float32 and arrays["a"].tolist() == [0.5, -1.0]
    with pytest.raises(WireError, match="not an sslrl link message"):
        unpack(b"hello")
    with pytest.raises(WireError, match="truncated link message: array 'obs'"):
        unpack(data[:-20])
    with pytest.raises(ValueError, match="not one of the link's dtypes"):
        pack({}, {"o": np.array(["text"])})
    with pytest.raises(WireError, match="lacks obs"):
        decode_item(pack({"kind": "reset", "incarnation": "a", "seq": 1, "first_held": 1, "reward": 0.0,
                          "terminated": False, "truncated": False}))


def test_the_policy_crosses_in_float16_by_default_and_acts_the_same():
    weights = {"w": np.linspace(-2, 2, 1000, dtype=np.float32)}
    policy = decode_policy(encode_policy(Policy(run={"steps": 5}, version=7, weights=weights)))
    assert policy.version == 7 and policy.weights["w"].dtype == np.float16
    assert np.max(np.abs(policy.weights["w"].astype(np.float32) - weights["w"])) < 2e-3
    assert decode_policy(encode_policy(Policy(run={}, weights=weights), "float32")).weights["w"].dtype == np.float32
    assert len(encode_policy(Policy(run={}, weights=weights))) < len(encode_policy(Policy(run={}, weights=weights),
                                                                                   "float32"))


def _items(outbox: Outbox, kinds: str) -> list[Item]:
    out = []
    for kind in kinds:
        name = {"r": "reset", "s": "step", "c": "cut"}[kind]
        obs = np.zeros((3, 2, 2), np.uint8)
        item = Item(name, obs=obs if name != "cut" else None,
                    action=np.zeros(3, np.float32) if name == "step" else None)
        out.append(decode_item(outbox.put(item)))
    return out


def test_the_inbox_takes_each_item_once_in_order_and_restarts_at_a_reset_after_a_real_loss():
    box = Outbox("actor1", capacity=100)
    r1, s2, s3, r4, s5 = _items(box, "rssrs")
    inbox = Inbox()
    assert [inbox.admit(i) for i in (r1, s2, s2, s3)] == [True, True, False, True]
    assert inbox.duplicates == 1
    # s5 overtakes r4 while the actor still holds r4: wait for it, then take both in order
    assert not inbox.admit(s5) and inbox.last_seq == 3
    assert inbox.admit(r4) and inbox.admit(s5)
    # the actor dropped 6..7 (acknowledged to an inbox that was then rolled back to a checkpoint)
    box.ack("actor1", 5)
    s6, s7, r8, s9 = _items(box, "ssrs")
    box.ack("actor1", 7)
    assert r8.first_held == 6  # 6 and 7 were still held when r8 was first sent
    inbox2 = Inbox()
    inbox2.load_state_dict({"incarnation": "actor1", "last_seq": 5, "need_reset": False})
    resent = decode_item(box.resend_due(time.monotonic() + 5)[0])  # the oldest held item, now first_held 8
    assert resent.seq == 8 and resent.first_held == 8
    assert inbox2.admit(resent) and inbox2.dropped == 2 and inbox2.admit(s9)
    # a new actor process starts a new stream at its first reset
    other = Outbox("actor2", capacity=10)
    s, r = _items(other, "sr")
    assert not inbox2.admit(s) and inbox2.admit(r) and inbox2.incarnation == "actor2"


def test_items_that_overtook_a_lost_one_wait_in_the_inbox_and_only_the_lost_one_is_sent_again():
    box = Outbox("a", capacity=100, resend_s=1.0)
    r1, s2, s3, s4, s5 = _items(box, "rssss")
    inbox = Inbox()
    assert inbox.accept(r1) == [r1] and not inbox.gap
    assert inbox.accept(s3) == [] and inbox.accept(s4) == [] and inbox.gap  # s2 was lost on the way
    assert inbox.accept(s4) == [] and inbox.duplicates == 1
    box.ack("a", inbox.last_seq)  # the ack says "gap": the actor resends its oldest held item, s2, at once
    now = time.monotonic()
    (again,) = box.resend_gap(now)
    assert decode_item(again).seq == 2 and box.resend_gap(now + 0.1) == []  # once per resend_s / 4
    assert [decode_item(d).seq for d in box.resend_gap(now + 0.3)] == [2]
    assert [i.seq for i in inbox.accept(decode_item(again))] == [2, 3, 4] and not inbox.gap
    assert inbox.accept(s5) == [s5] and inbox.last_seq == 5 and inbox.dropped == 0
    # a new actor process: what waited from the old one is forgotten
    inbox.accept(_items(box, "ss")[1])
    assert inbox.gap
    other = Outbox("b", capacity=10)
    (r,) = _items(other, "r")
    assert inbox.accept(r) == [r] and not inbox.gap
    # ... and an item of the old process that was still on its way is a duplicate, not a stream to go back to
    duplicates = inbox.duplicates
    assert inbox.accept(s5) == [] and inbox.incarnation == "b" and inbox.duplicates == duplicates + 1
    restored = Inbox()
    restored.load_state_dict(inbox.state_dict())
    assert restored.accept(s5) == [] and restored.incarnation == "b"


def test_the_outbox_holds_until_acknowledged_and_resends_the_oldest_when_acks_stop():
    box = Outbox("a", capacity=3, resend_s=1.0, resend_batch=2)
    _items(box, "rss")
    assert box.full and box.first_held == 1
    assert box.resend_due() == []  # acks have not been missed yet
    later = time.monotonic() + 1.5
    assert [decode_item(d).seq for d in box.resend_due(later)] == [1, 2]
    assert box.resend_due(later + 0.5) == []  # at most once per resend_s
    box.ack("a", 2)
    assert len(box) == 1 and not box.full and box.first_held == 3
    box.ack("other", 3)
    assert len(box) == 1


# ------------------------------------------------------------------------------------------- the loops
class ToyReacher(gym.Env):
    """Pixels that show where the target is; reward for moving towards it (enough to tell a policy acts)."""

    def __init__(self, size: int = 40, episode_steps: int = 20, fail_every: int = 0) -> None:
        self.observation_space = gym.spaces.Box(0, 255, (6, size, size), np.uint8)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        self.size, self.episode_steps, self.fail_every = size, episode_steps, fail_every
        self.rng = np.random.default_rng(0)
        self.steps_taken = 0

    def _obs(self):
        obs = np.zeros(self.observation_space.shape, np.uint8)
        obs[:, :, int(self.t) % self.size] = 255
        return obs

    def reset(self, *, seed=None, options=None):
        self.t = 0
        return self._obs(), {}

    def step(self, action):
        from sslrl_core.errors import EnvFault

        self.steps_taken += 1
        if self.fail_every and self.steps_taken % self.fail_every == 0:
            raise EnvFault("the toy arm's reply was lost")
        self.t += 1
        return self._obs(), float(-abs(action[0] - 0.5)), False, self.t >= self.episode_steps, {}


def _train_cfg(steps: int, **extra) -> TrainConfig:
    values = {"env": "ros:reacher", "steps": steps, "seed_steps": 40, "image_size": 40, "eval_every": 60,
              "eval_episodes": 1, "checkpoint_every": 1000, "num_threads": 1, "replay_capacity": 2000}
    return TrainConfig(**{**values, **extra})


STATES_SEEN: set[str] = set()
"""The actor's states, which /learner/status must know (ros_nodes.contract.LEARNER_STATES)."""


def _actor_run(actor, out):
    try:
        out["actor"] = actor.run()
    except KeyboardInterrupt:  # the stop request reaches the actor too
        out["actor_stopped"] = True


def _run_split(tmp_path, link, env, steps, resume=False, stop_after=None):
    env_space = ToyReacher()
    learner = RemoteLearner(_train_cfg(steps), tiny_agent_config(), link, tmp_path, resume=resume,
                            obs_space=env_space.observation_space, action_space=env_space.action_space,
                            policy_period_s=0.05, progress=False)
    actor = RemoteActor(env, link, outbox_steps=50, resend_s=0.2, fault_backoff_s=0.01, progress=False)
    actor.status_hooks.append(lambda state, message, values: STATES_SEEN.add(state))
    out: dict = {}
    thread = threading.Thread(target=_actor_run, args=(actor, out), daemon=True)
    thread.start()
    if stop_after is not None:  # a stop request (SIGTERM) once the learner holds this many steps
        def stopper():
            while learner.env_steps < stop_after:
                time.sleep(0.01)
            _StopRequest.requested = True
        threading.Thread(target=stopper, daemon=True).start()
    try:
        out["learner"] = learner.train()
    finally:
        thread.join(timeout=30)
        _StopRequest.requested = False
    return out, learner, actor


def test_actor_and_learner_over_a_lossy_link_store_every_transition_once_and_the_policy_comes_back(tmp_path):
    link = MemoryLink(loss=0.15, dup=0.1, seed=3)
    env = ToyReacher(fail_every=37)
    out, learner, actor = _run_split(tmp_path, link, env, steps=120)
    assert out["learner"]["env_steps"] == 120 and learner.replay.transitions_written == 120
    assert out["learner"]["duplicates"] > 0 and out["learner"]["dropped"] == 0
    assert out["actor"]["resent"] > 0  # lost items were sent again, and came through once
    stored = learner.replay._action[:120]
    assert np.all(np.isfinite(stored)) and np.any(stored != 0)
    assert actor.stats["steps"] == 120 and actor.stats["faults"] > 0  # cut episodes stored nothing twice
    train = read_jsonl(tmp_path / "train.jsonl")
    assert sum(r["episode_length"] for r in train) == 120 and any(r.get("cut_by_fault") for r in train)
    assert actor.policy_version > 0 and out["learner"]["updates"] > 0  # the actor acted from sent weights
    evals = read_jsonl(tmp_path / "eval.jsonl")
    assert [e["step"] for e in evals][-1] == 120 and all(e["policy_version"] >= 0 for e in evals)
    assert (tmp_path / "ckpt" / "latest" / "replay.npz").exists()
    from ros_nodes.contract import LEARNER_STATES

    assert actor.stats["outbox_waits"] > 0 and "paused" in STATES_SEEN  # a full outbox was waited out
    assert STATES_SEEN <= set(LEARNER_STATES), STATES_SEEN


def test_a_stopped_learner_resumes_the_stream_where_its_checkpoint_left_it(tmp_path):
    link = MemoryLink(seed=1)
    with pytest.raises(KeyboardInterrupt):
        _run_split(tmp_path, link, ToyReacher(), steps=100, stop_after=50)
    link2 = MemoryLink(seed=2)
    out, learner, actor = _run_split(tmp_path, link2, ToyReacher(), steps=100, resume=True)
    assert out["learner"]["env_steps"] == 100 and learner.replay.transitions_written == 100
    train = read_jsonl(tmp_path / "train.jsonl")
    assert sum(r["episode_length"] for r in train) == 100
