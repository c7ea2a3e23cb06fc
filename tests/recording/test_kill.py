"""A recording whose process is killed with SIGKILL stays readable up to its last complete chunk."""

from __future__ import annotations

import signal
import subprocess
import sys
from itertools import islice
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader

from sslrl.recording.info import summarize
from sslrl.recording.reader import load_bag
from sslrl.recording.recover import recover_bag
from sslrl_core.replay import FrameReplayBuffer
from tests.recording import kill_writer as W
from tests.recording.helpers import synthetic_events

REPO = Path(__file__).resolve().parents[2]


def _reference(transitions: int) -> FrameReplayBuffer:
    buffer = FrameReplayBuffer(10_000, W.OBS_SHAPE, W.FRAME_STACK, (W.ACTION_DIM,))
    events = synthetic_events(W.SEED, W.OBS_SHAPE, W.FRAME_STACK, W.ACTION_DIM, [W.LENGTH] * 10_000,
                              ["truncated"] * 10_000)
    while buffer.transitions_written < transitions:
        kind, payload = next(events)
        buffer.add_reset(payload[0]) if kind == "reset" else buffer.add(*payload[:5])
    return buffer


def test_sigkilled_writer_leaves_a_bag_readable_to_its_last_complete_chunk(tmp_path):
    bag = tmp_path / "bag"
    proc = subprocess.Popen([sys.executable, "-m", "tests.recording.kill_writer", str(bag)], cwd=REPO,
                            stdout=subprocess.PIPE, text=True)
    try:
        # Episode 12's chunk is on disk; the writer is busy with later ones when the signal lands.
        assert list(islice(proc.stdout, 12))[-1].strip() == "episode 12"
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
    assert proc.returncode == -signal.SIGKILL
    assert not (bag / "metadata.yaml").exists() and len(list(bag.glob("*.mcap"))) > 1

    loaded = load_bag(bag)
    assert loaded.recovered
    n = len(loaded.buffer)
    assert n >= 12 * W.LENGTH
    reference = _reference(n)
    indices = np.arange(n)
    for a, b in zip(reference.gather(indices), loaded.buffer.gather(indices), strict=True):
        assert np.array_equal(a, b)
    assert all(e.length == W.LENGTH and e.end == "truncated" for e in loaded.episodes[:12])

    summary = summarize(bag)
    assert summary.recovered and summary.truncated and summary.transitions == n

    # recover: a closed bag that rosbags' indexed reader (like ros2 bag) opens, with the same transitions
    steps = recover_bag(bag, tmp_path / "fixed")
    assert steps == n + len(loaded.episodes)
    with Reader(tmp_path / "fixed") as reader:
        assert reader.message_count > 0
    fixed = load_bag(tmp_path / "fixed")
    assert not fixed.recovered
    for a, b in zip(reference.gather(indices), fixed.buffer.gather(indices), strict=True):
        assert np.array_equal(a, b)
