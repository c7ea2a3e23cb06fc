"""`--split remote-local` over two network namespaces joined by a veth pair (issue 28): the actor on the robot
host keeps acting through a 5 s link cut, and the learner host still stores every transition exactly once."""

from __future__ import annotations

import json
import subprocess
import time

import pytest

from sslrl_core.logger import read_jsonl
from sslrl_core.replay import FrameReplayBuffer
from tests.ros.helpers import wait_for
from tests.ros.test_two_hosts import LEARNER_FAST, ROBOT_ADDRESS, TWIN_FAST, _in_namespace, _ip, _stop, two_hosts

__all__ = ["two_hosts"]  # the fixture, imported for pytest

SPLIT_FAST = [a if a != "learner.seed_steps=1000" else "learner.seed_steps=50" for a in LEARNER_FAST]
"""The two-host test's settings with 50 seed steps: weights cross the link before the cut."""


def _summary(text: str, node: str) -> dict:
    for line in reversed(text.splitlines()):
        if line.startswith("{"):
            return json.loads(line)
    raise AssertionError(f"no summary of {node} in:\n{text[-3000:]}")


@pytest.mark.slow
def test_remote_local_acts_through_a_5_s_link_cut_and_stores_every_transition_once(tmp_path, two_hosts):
    robot_ns, learner_ns, veth_robot = two_hosts
    run, logs = tmp_path / "run", tmp_path / "logs"
    steps = ["--set", "learner.steps=150"]
    robot = _in_namespace(robot_ns, "-m", "sslrl", "up", "twin", "--role", "robot", "--split", "remote-local",
                          "--quiet", "--log-dir", str(logs / "robot"), *TWIN_FAST, *SPLIT_FAST, *steps)
    learner = _in_namespace(learner_ns, "-m", "sslrl", "up", "twin", "--robot-host", ROBOT_ADDRESS, "--split",
                            "remote-local", "--quiet", "--log-dir", str(logs / "learner"), "--set",
                            f"learner.out={run}", *SPLIT_FAST, *steps)
    actor_log, learner_log = logs / "robot" / "actor.log", logs / "learner" / "learner.log"
    try:
        wait_for(lambda: actor_log.exists() and "episode 1:" in actor_log.read_text(), 300,
                 "the actor's first episode over the link")
        time.sleep(1.0)  # into the second episode
        _ip("-n", robot_ns, "link", "set", veth_robot, "down")
        time.sleep(5.0)
        _ip("-n", robot_ns, "link", "set", veth_robot, "up")
        try:
            learner.communicate(timeout=300)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"the learner did not finish after the cut:\n{_stop(learner)[-3000:]}") from None
        assert learner.returncode == 0, learner_log.read_text()[-3000:]
        robot.wait(timeout=60)  # the actor ends the robot side when the learner says finished
    finally:
        _stop(learner)
        _stop(robot)
    summary, actor = _summary(learner_log.read_text(), "learner"), _summary(actor_log.read_text(), "actor")
    assert summary["env_steps"] == 150 and summary["dropped"] == 0 and summary["updates"] > 0
    assert FrameReplayBuffer.load(run / "ckpt" / "latest" / "replay.npz").transitions_written == 150
    # the robot side never waited for the link: no step timed out, the cut only delayed the items (a step refused
    # for want of a sure cube, "no target", is the twin's scene, not the link: it may cut an episode)
    faults = [line for line in actor_log.read_text().splitlines() if line.startswith("actor: ") and "failed:" in line]
    assert all("no target" in line for line in faults), faults
    assert actor["actor"]["faults"] == len(faults) and actor["unacknowledged"] == 0
    assert actor["policy_version"] > 0  # weights crossed back
    episodes = read_jsonl(run / "train.jsonl")
    assert sum(e["episode_length"] for e in episodes) == 150
    assert sum(bool(e.get("cut_by_fault")) for e in episodes) == actor["actor"]["cut"]
    assert all(e["episode_length"] == 50 for e in episodes if not any(k.startswith("cut_by") for k in e))
    for log in [*(logs / "robot").glob("*.log"), learner_log]:
        assert "Traceback" not in log.read_text(), log.name
    print(f"remote-local over the cut: {summary['duplicates']} duplicates dropped, {actor['resent']} items resent")
