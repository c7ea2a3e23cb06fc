"""`sslrl report --against paper`: ours next to the paper's published scores, the gap in the paper's stds."""

from __future__ import annotations

import json

import pytest
import yaml

from sslrl.experiments.cli import main
from sslrl.experiments.paper import best_paper_table, compare, comparison_markdown, load_paper_table
from sslrl.experiments.results import load_grid
from sslrl.experiments.tables import score_table
from tests.experiments.helpers import write_fake_manifest, write_fake_run

# Hand-checked: drq on cheetah-run, seeds 300, 360, 400, 500 -> IQM = mean(360, 400) = 380 (trim one of four at
# each end), seed std sqrt(21200 / 3) = 84.1; elo-sac-v3 on walker-walk, four seeds at 697.4 -> IQM 697.4, the
# paper's value exactly.
SCORES = {
    "drq": {"dmc:cheetah-run": [300.0, 360.0, 400.0, 500.0]},
    "elo-sac-v3": {"dmc:walker-walk": [697.4] * 4},
    "my-agent": {"dmc:cheetah-run": [1.0] * 4},
}


@pytest.fixture()
def grid(tmp_path):
    out = tmp_path / "grid"
    for agent, envs in SCORES.items():
        for env, scores in envs.items():
            for seed, score in enumerate(scores):
                write_fake_run(out, agent, env, seed, score)
    write_fake_manifest(out, list(SCORES), ["dmc:cheetah-run", "dmc:walker-walk"])
    return out


def test_against_the_papers_dmc_table(grid):
    table = score_table(load_grid(grid))
    paper = best_paper_table(table.envs)
    assert paper.label == "tab:DMC" and paper.seeds == 10
    comp = compare(table, paper)
    rows = {(r["agent"], r["env"]): r for r in comp.rows}
    drq = rows[("drq", "dmc:cheetah-run")]
    # tab:DMC prints DrQ on cheetah, run as 360.4 ± 67.7: z = (380 - 360.4) / 67.7 = 0.2895.
    assert drq["ours_iqm"] == pytest.approx(380.0)
    assert (drq["paper_iqm"], drq["paper_std"]) == (360.4, 67.7)
    assert drq["z"] == pytest.approx(19.6 / 67.7)
    elo = rows[("elo-sac-v3", "dmc:walker-walk")]
    assert (elo["paper_iqm"], elo["paper_std"]) == (697.4, 238.1) and elo["z"] == pytest.approx(0.0)
    assert len(comp.rows) == 2 and comp.missing_agents == ["my-agent"]
    text = comparison_markdown(comp)
    assert "| drq | cheetah, run | 380.0 ± 84.1 (4) | 360.4 ± 67.7 | +19.6 | +0.29 |" in text
    assert "Not in tab:DMC: my-agent." in text


def test_a_named_fixture_table(tmp_path, grid):
    fixture = tmp_path / "fixture.yaml"
    fixture.write_text(yaml.safe_dump({"table": "tab:fixture", "seeds": 3, "envs": ["dmc:cheetah-run"],
                                       "agents": {"drq": {"paper_name": "DrQ", "scores": {
                                           "dmc:cheetah-run": {"iqm": 400.0, "std": 40.0}}}}}))
    comp = compare(score_table(load_grid(grid)), load_paper_table(str(fixture)))
    (row,) = comp.rows
    assert row["z"] == pytest.approx(-0.5)  # (380 - 400) / 40
    assert comp.missing_agents == ["elo-sac-v3", "my-agent"]


def test_cli_writes_and_prints_the_comparison(grid, capsys):
    assert main(["report", "--grid", str(grid), "--no-plots", "--against", "paper"]) == 0
    printed = capsys.readouterr().out
    assert "Ours against the paper's tab:DMC" in printed and "+0.29" in printed
    saved = json.loads((grid / "report" / "paper_comparison.json").read_text())
    assert saved["paper_table"] == "tab:DMC" and len(saved["rows"]) == 2


def test_unknown_table_is_a_clear_error(grid, capsys):
    assert main(["report", "--grid", str(grid), "--no-plots", "--against", "tab-x"]) == 2
    assert "no paper table 'tab-x'; known: dmc6, dmc-hard, atari7" in capsys.readouterr().err


def test_paper_tables_are_complete():
    for name, agents, envs in (("dmc6", 29, 6), ("dmc-hard", 13, 2), ("atari7", 13, 7)):
        table = load_paper_table(name)
        assert len(table.iqm) == agents and len(table.envs) == envs
        assert all(set(table.iqm[a]) == set(table.envs) for a in table.iqm)


def test_paper_dmc6_suite_is_the_papers_grid(tmp_path):
    from sslrl.experiments.grid import plan_grid
    from sslrl.experiments.suites import load_suite

    suite = load_suite("paper-dmc6")
    assert suite.envs == load_paper_table("dmc6").envs
    specs = plan_grid(suite, ["sac-aug-100", "drq", "elo-sac-v3"], list(range(10)), tmp_path)
    assert len(specs) == 3 * 6 * 10
    assert {s.train["steps"] for s in specs} == {100_000} and {s.agent_config["batch_size"] for s in specs} == {512}
    renders = {s.label: s.train["image_size"] for s in specs}
    assert renders == {"sac-aug-100": None, "drq": 84, "elo-sac-v3": 116}  # None: the env's 100 px


def test_paper_robot_suite_is_the_papers_robot_figure(tmp_path):
    """fig:robotres: five agents (ELo-SAC with its cheetah-run weights), 10 seeds, 100k steps, batch 512, frame stack
    1, action repeat 1 on the twin reacher; `sslrl report` draws return against env steps, IQM with a 95 % band."""
    from sslrl.experiments.grid import plan_grid
    from sslrl.experiments.report import write_report
    from sslrl.experiments.suites import load_suite

    suite = load_suite("paper-robot")
    assert suite.envs == ["twin:reacher"]
    assert suite.agents == ["sac-noaug", "sac-aug-100", "drq", "curl", "elo-sac"]
    specs = plan_grid(suite, suite.agents, list(range(10)), tmp_path / "plan")
    assert len(specs) == 5 * 10
    assert {s.train["steps"] for s in specs} == {100_000}
    assert {(s.train["frame_stack"], s.train["action_repeat"]) for s in specs} == {(1, 1)}
    assert {s.agent_config["batch_size"] for s in specs} == {512}
    elo = next(s for s in specs if s.label == "elo-sac")
    assert "cheetah-run" in elo.agent_config["description"]

    grid = tmp_path / "grid"  # a tiny synthetic grid of the figure: 4 seeds, 3 evaluations per run
    for rank, agent in enumerate(suite.agents):
        for seed in range(4):
            curve = [(s, rank * s / 1000.0 + seed) for s in (10_000, 50_000, 100_000)]
            write_fake_run(grid, agent, "twin:reacher", seed, curve[-1][1], curve=curve)
    write_fake_manifest(grid, suite.agents, suite.envs)
    results = load_grid(grid)
    steps, returns = results.curves("elo-sac", "twin:reacher")
    assert steps.tolist() == [10_000, 50_000, 100_000] and returns.shape == (4, 3)
    paths = write_report(grid, tmp_path / "report")
    data = paths["curves"].read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
