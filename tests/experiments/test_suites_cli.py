"""Suites are valid and match the paper; the subcommands are registered under `sslrl`; backend selection."""

from __future__ import annotations

import pytest
from dm_control import suite as dm_suite

from sslrl.experiments import cli as experiments_cli
from sslrl.experiments.backends import InlineBackend, LocalBackend, make_backend
from sslrl.experiments.search_space import DMC6
from sslrl.experiments.suites import available_suites, load_suite
from sslrl_core.config import ConfigError
from tests.experiments.helpers import TINY_SUITE, write_suite


def test_the_paper_suites():
    assert {"dmc6", "dmc-hard", "twin"} <= set(available_suites())
    dmc6 = load_suite("dmc6")
    assert dmc6.envs == list(DMC6)  # tab:DMC's column order, and the v3 search's tasks
    assert dmc6.reference_scores == {"dmc:ball_in_cup-catch": 913, "dmc:cartpole-swingup": 759,
                                     "dmc:cheetah-run": 344, "dmc:finger-spin": 901, "dmc:reacher-easy": 601,
                                     "dmc:walker-walk": 612}
    assert load_suite("dmc-hard").envs == ["dmc:hopper-hop", "dmc:reacher-hard"]
    assert load_suite("twin").envs == ["twin:reacher"]
    atari = load_suite("atari7")  # Atari-100k: 400k frames, learning from step 1600, 84x84 frames
    assert len(atari.envs) == 7 and atari.train["steps"] == 400_000 and atari.train["seed_steps"] == 1600
    for name in available_suites():
        s = load_suite(name)
        assert s.train["steps"] == (400_000 if name == "atari7" else 100_000) and s.train["eval_episodes"] == 10
        for env in s.envs:
            family, task = env.split(":")
            if family == "dmc":
                assert tuple(task.split("-", 1)) in dm_suite.ALL_TASKS
            elif family == "atari":
                from sslrl.atari import atari_settings

                assert task in atari_settings()["paper_games"]
            else:
                from sim_twin.reacher_task import TASKS

                assert task in TASKS


@pytest.mark.parametrize("change, message", [
    ({"envs": ["gym:cartpole"]}, "unknown environment family"),
    ({"train": {"stepz": 1}}, "unknown train key"),
    ({"train": {"seed": 1}}, "may not set"),
    ({"colour": "red"}, "unknown suite key"),
    ({"reference_scores": {"dmc:hopper-hop": 1}}, "not in the suite"),
])
def test_bad_suites_are_refused(tmp_path, change, message):
    path = write_suite(tmp_path / "bad.yaml", {**TINY_SUITE, **change})
    with pytest.raises((ConfigError, ValueError), match=message):
        load_suite(str(path))
    known = "atari7, dmc-hard, dmc6, paper-dmc6, paper-robot, twin"
    with pytest.raises(ConfigError, match=f"unknown suite 'nope'; known suites: {known}"):
        load_suite("nope")


def test_subcommands_are_registered_under_sslrl():
    from sslrl.cli import build_parser

    parser = build_parser()
    args = parser.parse_args(["bench", "--suite", "dmc6", "--agents", "drq,curl,elo-sac-v3", "--seeds", "10"])
    assert args.func is experiments_cli.cmd_bench and args.backend == "local" and args.seeds == 10
    args = parser.parse_args(["search", "--variant", "elo-sac-v2", "--out", "x", "--backend", "ray",
                              "--address", "auto"])
    assert args.func is experiments_cli.cmd_search and args.address == "auto"
    assert parser.parse_args(["report", "--grid", "g"]).func is experiments_cli.cmd_report


def test_backend_selection():
    assert isinstance(make_backend("local", workers=0), InlineBackend)
    with make_backend("local", workers=1) as backend:
        assert isinstance(backend, LocalBackend) and backend.workers == 1
    with pytest.raises(ValueError, match="--address only applies"):
        make_backend("local", address="auto")
    with pytest.raises(ValueError, match="unknown backend"):
        make_backend("slurm")
