"""`sslrl train --record-bag` on a tiny DMControl run; `sslrl bag info` summarises it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from sslrl.cli import main
from sslrl.recording.reader import load_bag
from sslrl_core.logger import read_jsonl
from sslrl_core.replay import FrameReplayBuffer


@pytest.mark.slow
def test_recorded_run_is_the_runs_replay_buffer(recorded_run):
    run, bag = recorded_run
    replay = FrameReplayBuffer.load(run / "replay.npz")  # the workspace's own buffer, saved at the end
    loaded = load_bag(bag)
    indices = np.arange(replay.transitions_written)
    for a, b in zip(replay.gather(indices), loaded.buffer.gather(indices), strict=True):
        assert np.array_equal(a, b)
    assert loaded.meta.env == "dmc:cartpole-swingup" and loaded.meta.info["action_repeat"] == 8
    assert len(list(bag.glob("*.mcap"))) > 1  # --bag-split-mb split it


@pytest.mark.slow  # its fixture trains a recorded run; the bag round trip itself is in test_roundtrip
def test_bag_info_summarises_episodes_and_returns(recorded_run, capsys):
    run, bag = recorded_run
    assert main(["bag", "info", str(bag), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    episodes = read_jsonl(run / "train.jsonl")
    assert summary["episodes"] == summary["complete_episodes"] == len(episodes) == 2
    assert np.allclose(summary["returns"], [e["episode_return"] for e in episodes], atol=1e-4)
    assert summary["transitions"] == sum(e["episode_length"] for e in episodes) == 50
    counts = {t["name"]: t["count"] for t in summary["topics"]}
    assert counts["/sslrl/obs/camera/image"] == 52 and counts["/sslrl/action"] == counts["/sslrl/reward"] == 50
    assert counts["/sslrl/episode"] == 4 and not summary["recovered"] and summary["duration_s"] > 0
    assert main(["bag", "info", str(bag)]) == 0
    text = capsys.readouterr().out
    assert "Episodes:     2 (2 complete)" in text and "/sslrl/obs/camera/image" in text
