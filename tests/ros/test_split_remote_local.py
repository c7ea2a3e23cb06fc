"""The remote-local split over real rclpy: its stack specs and the actor's and learner's links on the /split topics.
The whole stack split over two network namespaces, with a link cut: tests/ros/test_two_hosts_remote_local.py."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from ros_nodes import contract
from ros_nodes.launcher import load_stack, split_specs
from ros_nodes.split_link import RosActorLink, RosLearnerLink, _message
from sslrl_core.config import TrainConfig
from sslrl_core.remote.actor import RemoteActor
from sslrl_core.remote.learner import RemoteLearner
from tests.core.helpers import tiny_agent_config
from tests.core.test_remote_split import ToyReacher
from tests.ros.helpers import Probe, wait_for


def test_remote_local_turns_the_learner_into_an_actor_on_the_robot_side_and_a_remote_learner():
    specs = load_stack("twin")
    robot = split_specs(specs, "robot", "remote-local")
    assert [(s.name, s.module, s.main) for s in robot][-1] == ("actor", "ros_nodes.actor_node", True)
    assert [s.name for s in robot] == ["twin", "target", "calibration", "reset", "actor"]
    learner = split_specs(specs, "learner", "remote-local")
    assert [(s.name, s.module) for s in learner] == [("learner", "ros_nodes.remote_learner_node")]
    assert learner[0].parameters == robot[-1].parameters  # one parameter set reaches both hosts
    assert [s.name for s in split_specs(specs, "all", "remote-local")][-2:] == ["actor", "learner"]
    assert split_specs(specs, "learner") == [s for s in specs if s.main]  # remote-only: as before
    with pytest.raises(ValueError, match="--split 'local'"):
        split_specs(specs, "all", "local")


def test_actor_and_learner_links_over_rclpy_carry_every_transition_once_and_the_weights_back(tmp_path):
    robot, learner_host = Probe("split_robot"), Probe("split_learner")
    try:
        actor_link, learner_link = RosActorLink(robot.node), RosLearnerLink(learner_host.node)
        space = ToyReacher()
        cfg = TrainConfig(env="ros:reacher", steps=80, seed_steps=30, image_size=40, eval_every=0, eval_episodes=1,
                          checkpoint_every=1000, num_threads=1, replay_capacity=500)
        learner = RemoteLearner(cfg, tiny_agent_config(), learner_link, tmp_path, obs_space=space.observation_space,
                                action_space=space.action_space, policy_period_s=0.1, policy_dtype="float32",
                                progress=False)
        actor = RemoteActor(ToyReacher(), actor_link, outbox_steps=40, resend_s=0.3, progress=False)
        corrupt = robot.node.create_publisher(contract.SPLIT_ITEMS.type, contract.SPLIT_ITEMS.name,
                                              contract.SPLIT_ITEMS.qos_pub)
        out: dict = {}
        thread = threading.Thread(target=lambda: out.setdefault("actor", actor.run()), daemon=True)
        thread.start()
        wait_for(lambda: corrupt.get_subscription_count() > 0, 20, "the learner's subscription")
        corrupt.publish(_message(b"SSLRL-WIRE-1\n\xff\xff\xff\xff"))  # a truncated message from the network
        result = learner.train()
        thread.join(timeout=30)
        assert result["env_steps"] == 80 and learner.replay.transitions_written == 80
        assert result["rejected"] >= 1 and result["dropped"] == 0
        assert out["actor"]["policy_version"] > 0 and actor.stats["policy_loads"] > 0
        own = {k: v.detach().numpy() for k, v in learner.agent.actor.state_dict().items()}
        sent = actor.agent.actor.state_dict()
        assert all(np.allclose(sent[k].numpy(), own[k]) or actor.policy_version < learner.updates for k in own)
        assert actor_link.bytes_in > 0 and learner_link.bytes_in > 80 * 6 * 40 * 40
    finally:
        robot.close()
        learner_host.close()


def test_sslrl_status_names_the_actors_link_in_remote_local():
    from diagnostic_msgs.msg import DiagnosticStatus, KeyValue

    from ros_nodes.status import link_line

    values = {"rx_bytes_per_s": "3100000", "tx_bytes_per_s": "612000", "split": "remote-local",
              "policy_version": "41", "unacknowledged": "3"}
    msg = DiagnosticStatus(values=[KeyValue(key=k, value=v) for k, v in values.items()])
    assert link_line(msg) == ("link: in 3.1 MB/s, out 612 kB/s (the actor's /split messages, last 3 s; policy v41, "
                              "3 items unacknowledged)")


def test_the_status_env_step_is_live_between_state_changes():
    """`/learner/status` publishes on state changes and republishes at 1 Hz: the republish carries env_step as it
    is then, not as it was at the last change (what `sslrl status` and bench_split read)."""
    from ros_nodes.learner_status import LearnerStatus

    class Sent:
        def __init__(self) -> None:
            self.messages = []

        def sent(self, msg) -> None:
            self.messages.append({kv.key: kv.value for kv in msg.values})

    probe, meter, steps = Probe("status_live"), Sent(), [0]
    try:
        status = LearnerStatus(probe.node, meter)
        status.extra = lambda: {"step_p50_s": 0.1}
        status.add_values(lambda: {"env_step": steps[0]})
        status.publish("running", "collecting", {"env_step": 0, "faults": 0})
        steps[0] = 57
        wait_for(lambda: meter.messages[-1]["env_step"] == "57", 10, "a republish with env_step 57")
        assert meter.messages[-1]["state"] == "running" and meter.messages[-1]["step_p50_s"] == "0.1"
        assert meter.messages[-1]["faults"] == "0" and meter.messages[0]["env_step"] == "0"
    finally:
        probe.close()
