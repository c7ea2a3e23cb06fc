"""``sslrl video``: twin evaluation episodes of a trained run and the episodes of a recording, as MP4."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from calibration.overlays import BANNER_HEIGHT_PX
from sslrl.bringup.video import compose_frame
from tests.ros.helpers import sslrl


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A 10-step twin run (two 5-step episodes) with its checkpoint and a bag of both episodes."""
    root = tmp_path_factory.mktemp("video")
    proc = sslrl("train", "--env", "twin:reacher", "--agent", "sac-aug-100", "--steps", "10", "--seed-steps", "10",
                 "--batch-size", "4", "--set", "hidden_dim=32", "--env-arg", "episode_steps=5", "--eval-episodes", "1",
                 "--eval-every", "100", "--checkpoint-every", "5", "--fast-render", "--quiet", "--threads", "1",
                 "--replay-capacity", "100", "--record-bag", str(root / "bag"), "--out", str(root / "run"),
                 timeout=180)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return root


@pytest.mark.slow
def test_a_video_of_two_twin_evaluation_episodes(tiny_run):
    out = tiny_run / "eval.mp4"
    proc = sslrl("video", "--checkpoint", str(tiny_run / "run"), "--env", "twin:reacher", "--episodes", "2",
                 "--env-arg", "episode_steps=4", "--scale", "2", "--out", str(out), timeout=180)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    frames = iio.imread(out)
    assert frames.shape == (2 * (4 + 1), 100 * 2 + BANNER_HEIGHT_PX, 2 * 100 * 2, 3)  # top | front, banner above
    assert frames[:, :BANNER_HEIGHT_PX].mean() < frames[:, BANNER_HEIGHT_PX:].mean()  # the dark banner with text
    assert frames[0, :BANNER_HEIGHT_PX].max() > 200


@pytest.mark.slow
def test_a_video_of_a_recording(tiny_run):
    out = tiny_run / "bag.mp4"
    proc = sslrl("video", "--bag", str(tiny_run / "bag"), "--out", str(out), timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    frames = iio.imread(out)
    assert frames.shape == (2 * (5 + 1), 100 * 3 + BANNER_HEIGHT_PX, 2 * 100 * 3, 3)
    one = sslrl("video", "--bag", str(tiny_run / "bag"), "--episodes", "1", "--out", str(tiny_run / "one.mp4"))
    assert one.returncode == 0 and iio.imread(tiny_run / "one.mp4").shape[0] == 6


def test_compose_frame_puts_the_views_side_by_side():
    obs = np.zeros((6, 10, 10), np.uint8)
    obs[:3] = 50  # top
    obs[3:] = 200  # front
    frame = compose_frame(obs, 1, 2, ["x"])
    assert frame.shape == (BANNER_HEIGHT_PX + 20, 40, 3)
    assert (frame[BANNER_HEIGHT_PX:, :20] == 50).all() and (frame[BANNER_HEIGHT_PX:, 20:] == 200).all()
    stacked = np.concatenate([np.full((6, 10, 10), 7, np.uint8), obs])  # frame stack 2: only the newest is shown
    assert np.array_equal(compose_frame(stacked, 2, 2, ["x"]), frame)
