"""The ROS learner records its transitions with ``record_bag``; the bag holds the run's episodes."""

from __future__ import annotations

import pytest

from sslrl.recording.info import summarize
from sslrl_core.logger import read_jsonl
from tests.ros.helpers import start


@pytest.mark.slow
def test_the_learner_records_a_bag(tmp_path, support_stack):
    run, bag = tmp_path / "run", tmp_path / "bag"
    learner = start("-m", "ros_nodes.learner_node", "--ros-args", "-p", f"out:={run}", "-p", "steps:=40",
                    "-p", "seed_steps:=30", "-p", "batch_size:=8", "-p", "hidden_dim:=32", "-p", "episode_steps:=20",
                    "-p", "eval_every:=0", "-p", "eval_episodes:=1", "-p", "image_size:=48", "-p", "crop_size:=40",
                    "-p", f"record_bag:={bag}")
    out = learner.communicate(timeout=300)[0]
    assert learner.returncode == 0, out[-3000:]
    summary = summarize(bag)
    assert not summary.recovered and summary.transitions == 40 and summary.cameras == ("top", "front")
    returns = [e["episode_return"] for e in read_jsonl(run / "train.jsonl")]
    assert summary.returns == pytest.approx(returns, abs=1e-5)
