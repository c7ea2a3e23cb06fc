"""A camera that stops publishing, on the twin stack with the real learner node: its steps and resets time out
(faults, not transitions), the learner rides through with its bounded retries, and once the frames come back it
finishes the requested steps with exactly that many stored transitions; its summary carries the step timing."""

from __future__ import annotations

import threading

import pytest

from ros_nodes import contract
from sslrl_core.checkpoint import load_checkpoint
from sslrl_core.logger import read_jsonl
from tests.ros.helpers import Probe, sslrl, start, stop, wait_for
from tests.ros.test_twin_stack import _last_json

RELAYED = "/test_relay/top/image_small"


class CameraRelay:
    """The top camera's small frames, passed on to the learner (remapped to RELAYED) while ``on`` is set: the test
    switches the camera off without touching the arm."""

    def __init__(self, probe: Probe) -> None:
        topic = contract.image_small("top")
        self.on = threading.Event()
        self.on.set()
        self.passed = 0
        self.pub = probe.node.create_publisher(topic.type, RELAYED, topic.qos_pub)
        probe.node.create_subscription(topic.type, topic.name, self._relay, topic.qos_sub)

    def _relay(self, msg) -> None:
        if self.on.is_set():
            self.pub.publish(msg)
            self.passed += 1


def _learner(run, retries: int):
    return start("-m", "ros_nodes.learner_node", "--ros-args", "-r", f"/top/image_small:={RELAYED}",
                 "-p", f"out:={run}", "-p", "steps:=40", "-p", "seed_steps:=30", "-p", "batch_size:=8",
                 "-p", "hidden_dim:=32", "-p", "episode_steps:=20", "-p", "eval_every:=0",
                 "-p", "eval_episodes:=1", "-p", "checkpoint_every:=20", "-p", "image_size:=48",
                 "-p", "crop_size:=40", "-p", "step_timeout_s:=3.0", "-p", "fault_backoff_s:=0.5",
                 "-p", f"fault_retries:={retries}")


def _listen(probe: Probe) -> tuple[list, list]:
    states, moves = [], []
    probe.node.create_subscription(contract.LEARNER_STATUS.type, contract.LEARNER_STATUS.name,
                                   lambda m: states.append({kv.key: kv.value for kv in m.values} | {
                                       "message": m.message}), contract.LEARNER_STATUS.qos_sub)
    probe.node.create_subscription(contract.MOVE.type, contract.MOVE.name, moves.append, contract.MOVE.qos_sub)
    return states, moves


@pytest.mark.slow
def test_a_camera_that_stops_pauses_the_run_and_it_reaches_its_step_count(tmp_path, support_stack):
    run = tmp_path / "run"
    probe = Probe()
    learner = None
    try:
        relay = CameraRelay(probe)
        states, moves = _listen(probe)
        learner = _learner(run, retries=8)
        wait_for(lambda: len(moves) >= 5, 240, "five moves of the first episode")
        relay.on.clear()  # the top camera stops
        try:
            # two faults ridden through (the 1 Hz republication repeats a state: count the faults themselves)
            wait_for(lambda: any(int(s.get("faults", 0)) >= 2 for s in states), 120, "two faults of the learner")
        except AssertionError as exc:
            raise AssertionError(f"{exc}; status {states[-5:]}; learner said:\n{stop(learner)[-3000:]}") from None
        moves_while_off = len(moves)
        relay.on.set()  # and comes back
        out = learner.communicate(timeout=300)[0]
        assert learner.returncode == 0, out[-3000:]
        summary = _last_json(out)
        assert summary["env_steps"] == 40 and summary["faults"] >= 2
        assert {"fault", "retrying", "running", "finished"} <= set(summary["status_changes"])
        faults = read_jsonl(run / "faults.jsonl")
        assert faults and all("frames of top" in f["error"] for f in faults), faults
        assert faults[0]["where"] == "step" and {f["where"] for f in faults} <= {"step", "reset"}, faults
        episodes = read_jsonl(run / "train.jsonl")
        # cut at the 5th move or a later one (the 5th may still have had its frames): 4 or more completed steps
        assert episodes[0]["cut_by_fault"] and 4 <= episodes[0]["episode_length"] < 20, episodes
        counters = load_checkpoint(run)["counters"]
        # exactly the requested steps are stored, each a completed step: none for the steps the camera missed
        assert counters["env_steps"] == 40 and counters["replay_transitions"] == 40
        assert moves_while_off < len(moves)
        stats = summary["env_stats"]
        assert 0 < stats["step_p50_s"] <= stats["step_p95_s"] < 3.0 and stats["late_steps"] >= 0, stats
        assert "late_steps" in states[-1] and float(states[-1]["step_p95_s"]) > 0, states[-1]
    finally:
        if learner is not None and learner.poll() is None:
            stop(learner)
        probe.close()


@pytest.mark.slow
def test_past_the_fault_limit_the_learner_latches_the_arm_and_carries_on_after_sslrl_resume(tmp_path,
                                                                                             support_stack):
    """The camera stays off past fault_retries: instead of ending the run, the learner engages the arm's latched
    stop (here the twin's), says so on /learner/status, and after `sslrl resume` finishes its steps."""
    run = tmp_path / "run"
    probe = Probe()
    learner = None
    try:
        relay = CameraRelay(probe)
        states, moves = _listen(probe)
        latches = []
        probe.node.create_subscription(contract.LATCH.type, contract.LATCH.name, latches.append,
                                       contract.LATCH.qos_sub)
        learner = _learner(run, retries=1)
        wait_for(lambda: len(moves) >= 5, 240, "five moves of the first episode")
        relay.on.clear()
        try:
            held = wait_for(lambda: states and states[-1]["state"] == "latched" and states[-1], 120,
                            "the learner to latch the arm")
        except AssertionError as exc:
            raise AssertionError(f"{exc}; status {states[-5:]}; learner said:\n{stop(learner)[-3000:]}") from None
        assert "failed 2 times in a row" in held["message"] and "`sslrl resume`" in held["action"], held
        assert latches[-1].level == latches[-1].ERROR and "emergency stop" in latches[-1].message.lower()
        assert learner.poll() is None  # held, not ended
        moves_held = len(moves)
        relay.on.set()  # the operator fixes the camera, then resumes
        resumed = sslrl("resume", timeout=120)
        assert resumed.returncode == 0, resumed.stdout + resumed.stderr
        out = learner.communicate(timeout=300)[0]
        assert learner.returncode == 0, out[-3000:]
        summary = _last_json(out)
        assert summary["env_steps"] == 40 and summary["env_stats"]["operator_holds"] == 1
        assert "latched" in summary["status_changes"] and summary["status_changes"][-1] == "finished"
        assert len(moves) > moves_held
        counters = load_checkpoint(run)["counters"]
        assert counters["env_steps"] == 40 and counters["replay_transitions"] == 40
        faults = read_jsonl(run / "faults.jsonl")
        assert [f for f in faults if "released_after_s" in f], faults
    finally:
        if learner is not None and learner.poll() is None:
            stop(learner)
        probe.close()
