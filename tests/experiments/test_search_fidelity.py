"""The search as the authors ran it: pooled episodes, their per-variant statistic, no override of searched fields,
presets that carry the search's render size and head widths."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from sslrl.experiments.backends import InlineBackend
from sslrl.experiments.search import SearchConfig, fitness, run_search
from sslrl.experiments.search_space import VARIANTS, searched_overrides
from sslrl_core.config import load_agent_config
from tests.experiments import synthetic

RUNNER = "tests.experiments.synthetic:quadratic_run"


def test_fitness_pools_every_seeds_episodes():
    # Two seeds of 4 episodes each: the per-seed IQMs are 2.5 and 100, whose IQM over seeds (the old fitness) is
    # 51.25; pooled, the 8 returns' IQM is the mean of the middle four (3, 4, 100, 100) = 51.75, their mean 51.25.
    returns = {"a": [1.0, 2.0, 3.0, 4.0] + [100.0] * 4}
    assert fitness(returns, {}) == pytest.approx(51.75)
    assert fitness(returns, {}, pooling="mean") == pytest.approx(51.25)
    assert fitness(returns, {"a": 10.0}, pooling="mean") == pytest.approx(5.125)
    with pytest.raises(ValueError, match="pooling"):
        fitness(returns, {}, pooling="median")


def test_variants_pool_as_the_authors_servers():
    assert VARIANTS["elo-sac-v2"].pooling == "iqm"  # v2 server: trim_mean(results, 0.25, axis=None)
    assert VARIANTS["elo-sac-v3"].pooling == "mean"  # v3 server: np.mean, its trim_mean commented out


def _config(**changes) -> SearchConfig:
    v2 = VARIANTS["elo-sac-v2"]
    base = dict(variant="elo-sac-v2", losses=list(v2.losses), weight_scale="log10", init="product",
                envs=["dmc:cheetah-run"], seeds=[0, 1], popsize=6, generations=1, seed=0, base=v2.base,
                train={"steps": 100000, "eval_every": 10000, "eval_episodes": 10, "image_size": 116},
                agent={"batch_size": 128}, reference_scores={}, magnitudes=[84, 116], top=2,
                pooling=v2.pooling, loss_params={k: dict(p) for k, p in v2.loss_params})
    return SearchConfig(**{**base, **changes})


def test_presets_carry_render_size_and_head_widths(tmp_path, monkeypatch):
    monkeypatch.delenv(synthetic.LOG, raising=False)
    run_search(_config(), tmp_path, InlineBackend(), runner=RUNNER, progress=False)
    text = (tmp_path / "presets" / "best.yaml").read_text()
    assert "evaluate with --set-train" not in text and "render_size 116" in text
    agent = load_agent_config(str(tmp_path / "presets" / "best.yaml"))
    assert agent.render_size == 116 and agent.rl_aug.per_batch and agent.ssl_aug.per_batch
    params = {loss.name: loss.params for loss in agent.ssl}
    assert params["rotation-cls"] == {"hidden_dim": 50} and params["predict-fr-balanced"] == {"embed_dim": 256}
    particle = yaml.safe_load((tmp_path / "gen000" / "p00.yaml").read_text().split("\n", 1)[1])
    assert particle["render_size"] == 116


@pytest.mark.parametrize("agent, hit", [
    ({"rl_aug": {"magnitude": 100}}, "rl_aug.magnitude"),
    ({"ssl_aug": {"out_size": 64, "magnitude": 90}}, "ssl_aug.magnitude"),
    ({"ssl": []}, "ssl"),
])
def test_overrides_of_searched_fields_are_refused(tmp_path, agent, hit):
    assert hit in searched_overrides(agent)
    with pytest.raises(ValueError, match=f"the search sets {hit}"):
        run_search(_config(agent={"batch_size": 8, **agent}), tmp_path, InlineBackend(), runner=RUNNER,
                   progress=False)
    assert not (tmp_path / "search.json").exists()  # refused before anything is written
    assert searched_overrides({"batch_size": 8, "rl_aug": {"out_size": 64}, "hidden_dim": 32}) == []


def test_cli_refuses_set_of_a_searched_magnitude(tmp_path, capsys):
    from sslrl.experiments.cli import main

    code = main(["search", "--variant", "elo-sac-v2", "--out", str(tmp_path / "s"), "--popsize", "2",
                 "--generations", "1", "--seeds", "1", "--workers", "0", "--runner", RUNNER, "--quiet",
                 "--set", "rl_aug.magnitude=100"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "the search sets rl_aug.magnitude" in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "s" / "search.json").exists()  # refused before anything is written


def test_pooled_fitness_is_what_the_search_records(tmp_path, monkeypatch):
    monkeypatch.delenv(synthetic.LOG, raising=False)
    generations = run_search(_config(), tmp_path, InlineBackend(), runner=RUNNER, progress=False)
    record = generations[0]
    # quadratic_run returns [score + 0.1 s, score - 0.1 s] for seed s: pooled over seeds 0 and 1 the IQM is score.
    for scores, value in zip(record["scores"], record["fitness"], strict=True):
        assert np.isfinite(value) and scores["dmc:cheetah-run"] == pytest.approx([value, value])
