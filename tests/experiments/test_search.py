"""The ELo search: the swarm finds a known optimum, the paper's initialisations, decoding, presets that
`--agent` accepts, and a search killed midway that resumes without re-evaluating finished particles."""

from __future__ import annotations

import json
import os
import signal
import subprocess

import numpy as np
import pytest

from sslrl.experiments.backends import InlineBackend, LocalBackend
from sslrl.experiments.search import SearchConfig, Swarm, load_state, ranked_particles, run_search
from sslrl.experiments.search_space import V2_MAGNITUDES, VARIANTS, SearchSpace, initial_positions
from sslrl_core.config import load_agent_config
from tests.experiments import synthetic
from tests.experiments.helpers import cli, wait_for

V2 = VARIANTS["elo-sac-v2"]
RUNNER = "tests.experiments.synthetic:quadratic_run"


def test_swarm_finds_the_optimum_of_a_quadratic():
    target = np.array([0.2, 0.35, 0.5, 0.65, 0.8, 0.3, 0.7, 0.45])
    swarm = Swarm(dim=8, popsize=50, seed=1)
    best_value, best_x = -np.inf, None
    for _ in range(25):
        candidates = swarm.ask()
        xs = np.array([c.value for c in candidates])
        values = -np.sum((xs - target) ** 2, axis=1)  # maximum 0 at target
        swarm.tell(candidates, values.tolist())
        if values.max() > best_value:
            best_value, best_x = values.max(), xs[values.argmax()]
    assert np.abs(best_x - target).max() < 0.05 and best_value > -2e-3


def test_swarm_uses_the_papers_constants_and_initial_particles():
    space = SearchSpace(V2.losses, "log10")
    init = initial_positions(space, "product")
    swarm = Swarm(space.dim, popsize=50, seed=0, initial=init)
    config = swarm.optimizer._config  # nevergrad keeps the ConfPSO it was built from
    assert (config.popsize, config.omega, config.phip, config.phig) == (50, 0.5, 2.0, 2.0)
    first = np.array([c.value for c in swarm.ask()])
    assert np.allclose(first[:30], init) and not np.allclose(first[30:], first[30])  # 20 random ones
    assert np.all((first >= 0) & (first <= 1))


def test_v2_initialisation_is_the_product_of_magnitudes_and_one_hot_weights():
    space = SearchSpace(V2.losses, "log10")
    decoded = [space.decode(x) for x in initial_positions(space, "product")]
    assert len(decoded) == len(V2_MAGNITUDES) * len(V2.losses) == 30
    expected = {(m, m, tuple(0.0 if i == j else -4.0 for j in range(6))) for m in V2_MAGNITUDES for i in range(6)}
    assert {(p.m1, p.m2, p.weights) for p in decoded} == expected
    # ELo-SAC: the single losses at linear weight 1, m1 = m2 = 88
    linear = SearchSpace(VARIANTS["elo-sac"].losses, "linear")
    ones = [linear.decode(x) for x in initial_positions(linear, "one-hot")]
    assert [(p.m1, p.m2, p.weights.index(1.0), sum(p.weights)) for p in ones] == [(88, 88, i, 1.0) for i in range(6)]


def test_decoding_clips_and_maps_the_ranges():
    space = SearchSpace(V2.losses, "log10")
    p = space.decode(np.array([0.0, 1.0, 0.5, 0.0, 1.0, 0.25, 2.0, -1.0]))
    assert (p.m1, p.m2) == (84, 116) and p.weights == (0.0, -4.0, 4.0, -2.0, 4.0, -4.0)
    assert SearchSpace(V2.losses, "linear").decode(np.full(8, 0.5)).weights == (5.0,) * 6
    with pytest.raises(ValueError, match="8 coordinates"):
        space.decode(np.zeros(3))


def _config(**changes) -> SearchConfig:
    base = dict(variant="elo-sac-v2", losses=list(V2.losses), weight_scale="log10", init="product",
                envs=["dmc:cheetah-run"], seeds=[0, 1], popsize=6, generations=3, seed=0, base="sac-aug-100",
                train={"steps": 100000, "eval_every": 10000, "eval_episodes": 10, "image_size": 116},
                agent={"batch_size": 128}, reference_scores={}, magnitudes=[84, 116], top=3)
    return SearchConfig(**{**base, **changes})


def _search_cli(out, *extra: str) -> list[str]:
    return cli("search", "--variant", "elo-sac-v2", "--out", str(out), "--popsize", "6", "--generations", "3",
               "--seeds", "2", "--top", "3", "--workers", "0", "--runner", RUNNER, "--quiet", *extra)


@pytest.mark.slow
def test_search_killed_midway_resumes_without_reevaluating(tmp_path, monkeypatch):
    # The reference: an uninterrupted search with the same settings, its runs spread over a process pool.
    monkeypatch.delenv(synthetic.LOG, raising=False)
    with LocalBackend(workers=2) as pool:
        reference = run_search(_config(), tmp_path / "reference", pool, runner=RUNNER, progress=False)

    out, log, gate = tmp_path / "search", tmp_path / "calls.log", tmp_path / "gate"
    env = {**os.environ, synthetic.LOG: str(log), synthetic.BLOCK_AFTER: "18", synthetic.GATE: str(gate)}
    # 12 evaluations make generation 0 (6 particles x 2 seeds); the 19th (generation 1, particle 3) blocks.
    proc = subprocess.Popen(_search_cli(out), env=env, start_new_session=True, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)
    try:
        wait_for(lambda: log.is_file() and len(log.read_text().splitlines()) == 18 and len(load_state(out)) == 1,
                 120, "generation 0 and half of generation 1", proc)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert len(load_state(out)) == 1
    assert len(list((out / "gen001").glob("p*/*/seed*/result.json"))) == 6

    env = {**os.environ, synthetic.LOG: str(log)}
    done = subprocess.run(_search_cli(out), env=env, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    calls = log.read_text().splitlines()
    assert len(calls) == len(set(calls)) == 3 * 6 * 2  # every run evaluated exactly once across the kill
    resumed = load_state(out)
    assert [g["positions"] for g in resumed] == [g["positions"] for g in reference]
    assert [g["fitness"] for g in resumed] == [g["fitness"] for g in reference]
    assert "best fitness" in done.stdout

    # Resuming a finished search evaluates nothing; changing what defines it is refused.
    again = subprocess.run(_search_cli(out), env=env, capture_output=True, text=True, timeout=120)
    assert again.returncode == 0 and len(log.read_text().splitlines()) == 36
    other = subprocess.run(_search_cli(out, "--seed", "5"), env=env, capture_output=True, text=True, timeout=120)
    assert other.returncode == 2 and "other settings (seed)" in other.stderr


def test_best_particles_are_presets_that_agent_accepts(tmp_path, monkeypatch):
    monkeypatch.delenv(synthetic.LOG, raising=False)
    cfg = _config(generations=2)
    generations = run_search(cfg, tmp_path, InlineBackend(), runner=RUNNER, progress=False)
    ranked = ranked_particles(generations)
    best = SearchSpace(V2.losses, "log10").decode(np.array(ranked[0]["position"]))
    agent = load_agent_config(str(tmp_path / "presets" / "best.yaml"))
    assert (agent.rl_aug.magnitude, agent.ssl_aug.magnitude) == (best.m1, best.m2)
    assert [(loss.name, loss.weight) for loss in agent.ssl] == list(zip(V2.losses, best.weights, strict=True))
    assert agent.ssl_weight_scale == "log10" and agent.hidden_dim == 1024  # inherited from sac-aug-100
    assert ranked[0]["fitness"] == pytest.approx(synthetic.objective(best.m1, best.m2, list(best.weights)))
    assert sorted(p.name for p in (tmp_path / "presets").iterdir()) == ["best.yaml", "top01.yaml", "top02.yaml",
                                                                         "top03.yaml"]
    assert load_agent_config(str(tmp_path / "presets" / "top03.yaml")).ssl[0].name == "curl"
    # Each particle's runs used its own preset plus the search's batch size and 116 px frames.
    run = json.loads((tmp_path / "gen001" / "p00" / "dmc_cheetah-run" / "seed0" / "result.json").read_text())
    assert run["label"] == "p00" and run["agent"].endswith("gen001/p00.yaml")
    assert (run["batch_size"], run["image_size"]) == (128, 116)
