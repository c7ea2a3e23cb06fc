"""The learner keeps its preset's crop and render (elo-sac-v3: 116 px, crops 88 / 89, batch-wise); parameters
override them only when set."""

from __future__ import annotations

import pytest
import yaml

from ros_nodes.learner_node import ROBOT_TRAIN, TWIN_RENDER
from sslrl_core.config import load_agent_config
from sslrl_core.run_config import RunOptions, agent_for_run, train_config_for
from tests.ros.helpers import FAST_STACK, start, stop, wait_for


def learner_agent_config(image_size=None, **options):
    """The learner's agent and frame side for these run options, as ``learner_node.run`` resolves them."""
    opts = RunOptions(**options)
    given = {**ROBOT_TRAIN, **({"image_size": image_size} if image_size else {})}
    train = train_config_for(given, load_agent_config(opts.agent), fallback_image_size=TWIN_RENDER)
    cfg, notes = agent_for_run(opts, train.image_size)
    return cfg, train.image_size, notes


def test_elo_sac_v3_keeps_its_magnitudes_render_and_weights():
    cfg, image_size, notes = learner_agent_config(agent="elo-sac-v3", batch_size=64, hidden_dim=256)
    assert image_size == 116 and notes == []
    assert (cfg.rl_aug.magnitude, cfg.ssl_aug.magnitude) == (88, 89)
    assert (cfg.rl_aug.out_size, cfg.ssl_aug.out_size) == (84, 84)
    assert cfg.rl_aug.per_batch and cfg.ssl_aug.per_batch
    assert {loss.name: loss.weight for loss in cfg.ssl} == {
        "curl": -2.304, "dino": -4.0, "ae": -2.989, "predict-fr-balanced": 0.103, "extract-ar-balanced": -1.722,
        "rotation-cls": -3.481}
    assert (cfg.batch_size, cfg.hidden_dim) == (64, 256)


def test_presets_without_a_render_size_get_the_twins():
    cfg, image_size, notes = learner_agent_config(agent="sac-aug-100")
    assert image_size == TWIN_RENDER == 100 and cfg.rl_aug.magnitude == 100 and notes == []
    assert (cfg.batch_size, cfg.hidden_dim) == (512, 1024)  # not given: the preset's
    drq, size, _ = learner_agent_config(agent="drq")
    assert size == 84 and drq.rl_aug.kind == "shift"


def test_explicit_parameters_override_and_a_smaller_render_clamps_with_a_note():
    cfg, image_size, _ = learner_agent_config(agent="elo-sac-v3", crop_magnitude=96, crop_size=80)
    assert image_size == 116 and (cfg.rl_aug.magnitude, cfg.ssl_aug.magnitude) == (96, 96)
    assert cfg.rl_aug.out_size == 80
    cfg, image_size, notes = learner_agent_config(image_size=48, agent="elo-sac-v3", crop_size=40)
    assert image_size == 48 and (cfg.rl_aug.magnitude, cfg.ssl_aug.magnitude) == (48, 48)
    assert len(notes) == 2 and "crop window 88 exceeds the 48 px frames" in notes[0]


@pytest.fixture
def stack_at_116(tmp_path):
    """Twin, target, calibration and reset nodes publishing the learner's frames at 116 px."""
    proc = start("-m", "sslrl", "up", "twin", "--only", "twin,target,calibration,reset", "--quiet",
                 "--log-dir", str(tmp_path / "logs"), *FAST_STACK, "--set", "twin.small_size=116",  # the last wins
                 "--set", "twin.speed_m_per_s=0.15")
    yield proc
    stop(proc)


@pytest.mark.slow
def test_learner_node_runs_elo_sac_v3_with_its_crops(tmp_path, stack_at_116):
    run = tmp_path / "run"
    learner = start("-m", "ros_nodes.learner_node", "--ros-args", "-p", f"out:={run}", "-p", "agent:=elo-sac-v3",
                    "-p", "steps:=20", "-p", "seed_steps:=30", "-p", "batch_size:=8", "-p", "hidden_dim:=32",
                    "-p", "episode_steps:=20", "-p", "eval_every:=0", "-p", "eval_episodes:=1")
    try:
        out = learner.communicate(timeout=300)[0]
    finally:
        if learner.poll() is None:
            learner.kill()
    assert learner.returncode == 0, out[-3000:]
    wait_for(lambda: (run / "config.yaml").exists(), 5, "the run's config")
    saved = yaml.safe_load((run / "config.yaml").read_text())
    assert saved["train"]["image_size"] == 116 and saved["agent"]["render_size"] == 116
    assert (saved["agent"]["rl_aug"]["magnitude"], saved["agent"]["ssl_aug"]["magnitude"]) == (88, 89)
    assert saved["agent"]["rl_aug"]["per_batch"] is True
