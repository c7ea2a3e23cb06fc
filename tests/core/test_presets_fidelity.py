"""Every preset that reproduces a published agent resolves to the documented values: the paper's tables
(config/paper/), the authors' released weights (top8.json, evol_rl.npy), the official DrQ and CURL code."""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest
import torch
import yaml

from sslrl_core.augment import build_augmentation
from sslrl_core.config import CONFIG_ROOT, AugmentConfig, ConfigError, available_agents, load_agent_config
from sslrl_core.encoder import PixelEncoder
from sslrl_core.sac import SACAgent
from tests.core.helpers import random_batch, tiny_agent_config

PAPER = yaml.safe_load((CONFIG_ROOT / "paper" / "elo_weights.yaml").read_text())
CODE_ORDER = PAPER["code_loss_order"]


def _weights(name: str) -> dict[str, float]:
    return {loss.name: loss.weight for loss in load_agent_config(name).ssl}


def _released(key: str) -> tuple[int, int, dict[str, float]]:
    """(m_ssl, m_rl, log10 weights by loss) of a released [m1, m2, w...] record in the code's loss order."""
    m_ssl, m_rl, *weights = PAPER["released"][key]["data"]
    return m_ssl, m_rl, dict(zip(CODE_ORDER, weights, strict=True))


@pytest.mark.parametrize("key", ["top8.json", "evol_rl.npy"])
def test_released_elo_weights(key):
    cfg = load_agent_config(PAPER["released"][key]["preset"])
    m_ssl, m_rl, weights = _released(key)
    assert (cfg.rl_aug.magnitude, cfg.ssl_aug.magnitude) == (m_rl, m_ssl)
    assert cfg.ssl_weight_scale == "log10"
    assert _weights(cfg.name) == pytest.approx({k: round(v, 3) for k, v in weights.items()}, abs=1e-3)
    # The authors' ELo code: 116 px render, batch-wise crops, RotationCLS hidden 50, Predict-FR embedding 256.
    assert cfg.render_size == PAPER["render_size"] == 116
    assert cfg.rl_aug.per_batch and cfg.ssl_aug.per_batch
    params = {loss.name: loss.params for loss in cfg.ssl}
    for loss, head in PAPER["head_widths"].items():
        assert params[loss] == head


def test_elo_sac_v3_runs_the_released_linear_weights():
    linear = {name: 10 ** w if w > -4 else 0.0 for name, w in _weights("elo-sac-v3").items()}
    expected = {"predict-fr-balanced": 1.27, "extract-ar-balanced": 0.019, "ae": 0.001, "curl": 0.005,
                "rotation-cls": 0.0003, "dino": 0.0}
    for name, value in expected.items():
        assert linear[name] == pytest.approx(value, rel=0.12, abs=1e-12), name
    assert load_agent_config("elo-sac-v3-top8").ssl == load_agent_config("elo-sac-v3").ssl


@pytest.mark.parametrize("label", ["tab:elodmc", "tab:elodmc2", "tab:elodmc3", "tab:eloatari"])
def test_paper_table_readings(label):
    table = PAPER["paper_tables"][label]
    cfg = load_agent_config(table["preset"])
    assert cfg.ssl_weight_scale == table["scale"]
    assert _weights(cfg.name) == table["weights"]
    if "m_rl" in table:
        assert (cfg.rl_aug.magnitude, cfg.ssl_aug.magnitude) == (table["m_rl"], table["m_ssl"])


@pytest.mark.parametrize("version", ["v2", "v3"])
def test_code_order_reading_is_the_table_shifted(version):
    """The table prints code-ordered numbers under headers in another order; the run preset undoes that."""
    table = PAPER["paper_tables"]["tab:elodmc2" if version == "v2" else "tab:elodmc3"]
    printed = list(table["weights"].values())  # in the table's header order
    run = _weights(f"elo-sac-{version}")
    assert [run[name] for name in CODE_ORDER] == printed


def test_official_drq():
    cfg = load_agent_config("drq")
    assert cfg.render_size == 84 and cfg.rl_aug.kind == "shift" and cfg.rl_aug.pad == 4
    assert not cfg.rl_aug.per_batch and (cfg.drq_k, cfg.drq_m, cfg.drq_q_loss) == (2, 2, "sum")
    assert cfg.encoder_tau == cfg.critic_tau == 0.01  # the whole critic EMA'd at 0.01
    assert (cfg.alpha_lr, cfg.alpha_beta, cfg.actor_lr, cfg.critic_lr) == (1e-3, 0.9, 1e-3, 1e-3)
    assert cfg.encoder.tanh and cfg.encoder.conv_init == "orthogonal" and cfg.batch_size == 512
    old = load_agent_config("drq-curl-base")
    assert (old.encoder_tau, old.alpha_lr, old.alpha_beta, old.drq_q_loss, old.render_size) == (0.05, 1e-4, 0.5,
                                                                                                 "mean", None)
    assert old.encoder.conv_init == "delta-orthogonal"
    for variant, m in (("drq-100", 100), ("drq-88", 88)):
        v = load_agent_config(variant)
        assert v.render_size == 100 and v.rl_aug.kind == "crop" and v.rl_aug.magnitude == m and v.encoder_tau == 0.01


def test_curl_encoder_steps():
    assert load_agent_config("curl").ssl_encoder_steps == 1
    assert load_agent_config("curl-original").ssl_encoder_steps == 2
    with pytest.raises(ConfigError, match="ssl_encoder_steps"):
        load_agent_config("curl", {"ssl_encoder_steps": 3})


def test_atari_presets():
    cfg = load_agent_config("eff-rainbow")
    assert cfg.seed_steps == 1600 and not cfg.rainbow.uniform_seed_actions
    assert load_agent_config("elo-rainbow").seed_steps == 1600
    atari = yaml.safe_load((CONFIG_ROOT / "envs" / "atari.yaml").read_text())
    assert atari["terminal_on_life_loss"] is True  # the training env's; evaluation plays whole games


def test_every_preset_loads_and_paper_rows_name_presets():
    names = set(available_agents())
    assert "_elo-sac-code" not in names  # a base, not an agent
    for name in names:
        load_agent_config(name)
    for table in ("dmc6", "dmc-hard", "atari7"):
        rows = yaml.safe_load((CONFIG_ROOT / "paper" / f"{table}.yaml").read_text())["agents"]
        assert set(rows) <= names, set(rows) - names


def test_per_batch_crop_draws_one_offset_per_batch():
    x = torch.arange(6 * 1 * 12 * 12, dtype=torch.float32).reshape(6, 1, 12, 12).to(torch.uint8)
    for kind in ("crop", "shift", "translate"):
        extra = {"magnitude": 12, "out_size": 8} if kind == "crop" else (
            {"out_size": 8} if kind == "shift" else {"magnitude": 8, "out_size": 12})
        per_batch = build_augmentation(AugmentConfig(kind=kind, per_batch=True, **extra),
                                       torch.Generator().manual_seed(1))
        per_sample = build_augmentation(AugmentConfig(kind=kind, **extra), torch.Generator().manual_seed(1))
        offsets = [per_batch(x, return_offsets=True)[1] for _ in range(20)]
        assert all(torch.unique(top).numel() == 1 and torch.unique(left).numel() == 1 for top, left in offsets)
        assert len({(int(t[0]), int(l[0])) for t, l in offsets}) > 1  # a new offset for every batch
        top, left = per_sample(x, return_offsets=True)[1]
        assert torch.unique(top).numel() > 1 or torch.unique(left).numel() > 1, kind
    crop = build_augmentation(AugmentConfig(kind="crop", magnitude=12, out_size=8, per_batch=True),
                              torch.Generator().manual_seed(0))
    out, (top, left) = crop(x, return_offsets=True)
    t, l = int(top[0]), int(left[0])
    assert torch.equal(out, x[:, :, t:t + 8, l:l + 8])  # every sample cut at the one offset


def test_orthogonal_conv_init_fills_whole_kernels():
    from sslrl_core.config import EncoderConfig

    delta = PixelEncoder((3, 20, 20), EncoderConfig(num_layers=2, num_filters=8))
    full = PixelEncoder((3, 20, 20), EncoderConfig(num_layers=2, num_filters=8, conv_init="orthogonal"))
    w_delta, w_full = delta.trunk.net[2].weight, full.trunk.net[2].weight  # (8, 8, 3, 3)
    assert torch.count_nonzero(w_delta[:, :, 0, 0]) == 0 and torch.count_nonzero(w_full[:, :, 0, 0]) > 0
    flat = w_full.reshape(8, -1)  # rows orthogonal, scaled by the ReLU gain
    assert torch.allclose(flat @ flat.T, 2.0 * torch.eye(8), atol=1e-5)


def test_drq_sum_doubles_the_averaged_q_loss():
    batch = random_batch(np.random.default_rng(0))
    view = {"kind": "shift", "out_size": 32, "pad": 2}
    losses = {}
    for mode in ("mean", "sum"):
        torch.manual_seed(3)
        agent = SACAgent(tiny_agent_config("drq-curl-base", rl_aug=view, ssl_aug=view, drq_q_loss=mode),
                         (9, 40, 40), action_dim=2, seed=0)
        torch.manual_seed(7)  # the target's next actions are sampled from torch's global generator
        losses[mode] = agent.update(batch)["train/critic_loss"]
    assert losses["sum"] == pytest.approx(2 * losses["mean"], rel=1e-6)


def test_two_encoder_steps_move_the_encoder_further_and_resume():
    batch = random_batch(np.random.default_rng(0))
    crop = {"out_size": 32, "magnitude": 40}
    moved = {}
    for steps in (1, 2):
        torch.manual_seed(3)
        agent = SACAgent(tiny_agent_config("curl", rl_aug=crop, ssl_aug=crop, ssl_encoder_steps=steps),
                         (9, 40, 40), action_dim=2, seed=0)
        before = [p.detach().clone() for p in agent.critic.encoder.parameters()]
        torch.manual_seed(7)
        agent.update(batch)
        moved[steps] = sum(float((p.detach() - b).norm()) for p, b in zip(agent.critic.encoder.parameters(), before,
                                                                   strict=True))
        if steps == 2:
            twin = SACAgent(tiny_agent_config("curl", rl_aug=crop, ssl_aug=crop, ssl_encoder_steps=2),
                            (9, 40, 40), action_dim=2, seed=0)
            twin.load_state_dict(copy.deepcopy(agent.state_dict()))  # Adam shares loaded tensors: copy them
            torch.manual_seed(9)
            ma = agent.update(random_batch(np.random.default_rng(1)))
            torch.manual_seed(9)
            assert ma == twin.update(random_batch(np.random.default_rng(1)))
    assert moved[2] > moved[1] * 1.2 and math.isfinite(moved[2])


@pytest.mark.parametrize("preset, extra, render", [("drq", [], 84), ("drq", ["--image-size", "96"], 96)])
def test_sslrl_train_renders_at_the_presets_size_unless_told(tmp_path, preset, extra, render):
    from sslrl.cli import build_parser

    out = tmp_path / "run"
    args = build_parser().parse_args(["train", "--env", "dmc:cartpole-swingup", "--agent", preset, "--steps", "16",
                                      "--seed-steps", "8", "--eval-episodes", "1", "--env-arg", "time_limit=1",
                                      "--fast-render", "--set", "hidden_dim=16", "--batch-size", "4", "--quiet",
                                      "--no-buffer", "--out", str(out), *extra])
    assert args.func(args) == 0
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert saved["train"]["image_size"] == render and saved["train"]["seed_steps"] == 8


def test_elo_rl_view_crops_where_the_authors_buffer_puts_it():
    """ELo-SACv3 (116 px, m1 = 89, m2 = 88): the authors' buffer stores the centre 89 (offset 13) and CenterCrop(88)
    rounds 0.5 to 0, so their RL crops start at 13..17; a plain centre window would give 14..18."""
    from sslrl_core.augment import elo_buffer_offset, elo_buffer_size

    cfg = load_agent_config("elo-sac-v3")
    assert (cfg.rl_aug.centre, cfg.ssl_aug.centre) == ("elo-buffer", "elo-buffer")
    stored = elo_buffer_size(cfg.rl_aug, cfg.ssl_aug)
    assert stored == 89 and elo_buffer_offset(116, 89, 88) == 13 and elo_buffer_offset(116, 89, 89) == 13

    def offsets(view: AugmentConfig, buffer_size: int | None) -> set[int]:
        aug = build_augmentation(view, torch.Generator().manual_seed(0), buffer_size)
        return {int(v) for _ in range(300) for v in aug.sample_offsets(1, 116)}

    assert offsets(cfg.rl_aug, stored) == set(range(13, 18))
    assert offsets(cfg.ssl_aug, stored) == set(range(13, 19))
    floor = load_agent_config("elo-sac-v3", {"rl_aug": {"centre": "floor"}})  # the other choice, on request
    assert offsets(floor.rl_aug, elo_buffer_size(floor.rl_aug, floor.ssl_aug)) == set(range(14, 19))
    # The authors' transform itself: their buffer's floor crop to 89, then torchvision's CenterCrop arithmetic.
    x = torch.arange(116 * 116).reshape(1, 1, 116, 116)
    stored_frame = x[..., 13:13 + 89, 13:13 + 89]
    top = int(round((89 - 88) / 2.0))
    theirs = stored_frame[..., top:top + 88, top:top + 88]
    ours = x[..., 13:13 + 88, 13:13 + 88]
    assert torch.equal(theirs, ours)
    with pytest.raises(ConfigError, match="centre"):
        load_agent_config("elo-sac-v3", {"rl_aug": {"centre": "middle"}})


def test_rainbow_ssl_coefficient_is_the_authors_per_game_value():
    from sslrl_core.config import rainbow_for_env

    cfg = load_agent_config("rainbow-curl")
    assert cfg.rainbow.ssl_coeff is None  # resolved per game where the env is known
    assert rainbow_for_env(cfg, "atari:pong").rainbow.ssl_coeff == 0.01
    assert rainbow_for_env(cfg, "atari:private-eye").rainbow.ssl_coeff == 0.01
    assert rainbow_for_env(cfg, "atari:frostbite").rainbow.ssl_coeff == 1.0
    fixed = load_agent_config("rainbow-curl", {"rainbow": {"ssl_coeff": 0.5}})
    assert rainbow_for_env(fixed, "atari:pong").rainbow.ssl_coeff == 0.5  # a given value is kept
    sac = load_agent_config("curl")
    assert rainbow_for_env(sac, "atari:pong") is sac
