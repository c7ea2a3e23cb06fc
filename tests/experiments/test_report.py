"""Tables in the paper's layout and PNG plots from a grid directory (written here by hand, with known numbers)."""

from __future__ import annotations

import math

import pytest

from sslrl.experiments.cli import main
from sslrl.experiments.plots import plot_relative_scores
from sslrl.experiments.results import load_grid
from sslrl.experiments.tables import env_label, latex_table, markdown_table, score_table
from tests.experiments.helpers import write_fake_manifest, write_fake_run

ENVS = ["dmc:cheetah-run", "dmc:ball_in_cup-catch"]  # manifest order, not alphabetical
SCORES = {  # agent -> env -> seed scores
    "drq": {"dmc:cheetah-run": [1.0, 2.0, 3.0, 100.0], "dmc:ball_in_cup-catch": [10.0, 10.0, 30.0, 30.0]},
    "curl": {"dmc:cheetah-run": [5.0, 5.0, 5.0, 5.0], "dmc:ball_in_cup-catch": [40.0, 40.0, 40.0, 40.0]},
    "sac-aug-100": {"dmc:cheetah-run": [0.5, 0.5, 0.5, 0.5], "dmc:ball_in_cup-catch": [5.0, 5.0, 5.0, 5.0]},
}


@pytest.fixture()
def grid(tmp_path):
    out = tmp_path / "grid"
    for agent, envs in SCORES.items():
        for env, scores in envs.items():
            for seed, score in enumerate(scores):
                write_fake_run(out, agent, env, seed, score, curve=[(100, score / 2), (200, score)])
    write_fake_manifest(out, list(SCORES), ENVS)
    return out


def test_scores_iqm_std_and_relative_score(grid):
    table = score_table(load_grid(grid))
    assert table.agents == ["drq", "curl", "sac-aug-100"] and table.envs == ENVS
    assert table.iqm["drq"]["dmc:cheetah-run"] == pytest.approx(2.5)  # middle two of 1, 2, 3, 100
    assert table.std["drq"]["dmc:cheetah-run"] == pytest.approx(math.sqrt(7205 / 3))
    assert table.iqm["drq"]["dmc:ball_in_cup-catch"] == pytest.approx(20.0)
    # cheetah IQMs 2.5, 5, 0.5: mean 8/3, sample std 2.2546; cup IQMs 20, 40, 5: mean 65/3, sample std 17.559
    sd1 = math.sqrt(((2.5 - 8 / 3) ** 2 + (5 - 8 / 3) ** 2 + (0.5 - 8 / 3) ** 2) / 2)
    sd2 = math.sqrt(((20 - 65 / 3) ** 2 + (40 - 65 / 3) ** 2 + (5 - 65 / 3) ** 2) / 2)
    expected_curl = (5 - 8 / 3) / sd1 + (40 - 65 / 3) / sd2
    assert table.relative["curl"] == pytest.approx(expected_curl)
    assert sum(table.relative.values()) == pytest.approx(0.0, abs=1e-9)


def test_markdown_and_latex_tables_carry_the_numbers(grid):
    table = score_table(load_grid(grid))
    md = markdown_table(table)
    header, rule, drq, curl, base = md.splitlines()[:5]
    assert header == "| Agent | cheetah, run | ball_in_cup, catch | Relative Score |"
    assert drq.startswith("| drq | 2.5 ± 49.0 | 20.0 ± 11.5 |")
    assert "**5.0 ± 0.0**" in curl and "**40.0 ± 0.0**" in curl  # best of each column in bold
    assert f"**{table.relative['curl']:.3f}**" in curl
    assert "0.5 ± 0.0" in base and "over 4 seeds" in md
    tex = latex_table(table, caption="tiny", label="tab:tiny")
    assert r"\textbf{Agent} & cheetah,~run & ball\_in\_cup,~catch & Relative~Score \\" in tex
    assert r"\textbf{drq} & 2.5 $\pm$ 49.0 & 20.0 $\pm$ 11.5 &" in tex
    assert r"\textbf{5.0 $\pm$ 0.0}" in tex and r"\textbf{sac-aug-100}" in tex
    assert r"\caption{tiny}" in tex and r"\label{tab:tiny}" in tex and tex.count(r"\\") == 4


def test_report_command_writes_tables_and_pngs(grid, tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["report", "--grid", str(grid), "--out", str(out)]) == 0
    assert "| drq | 2.5 ± 49.0 |" in capsys.readouterr().out
    for name in ("results.md", "results.tex", "scores.json"):
        assert (out / name).stat().st_size > 0
    for name in ("curves.png", "relative_scores.png"):
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000
    assert main(["report", "--grid", str(tmp_path / "missing")]) == 2


def test_curves_align_seeds_and_single_agent_plots(grid, tmp_path):
    results = load_grid(grid)
    steps, returns = results.curves("drq", "dmc:cheetah-run")
    assert steps.tolist() == [100, 200] and returns[:, 1].tolist() == [1.0, 2.0, 3.0, 100.0]
    path = plot_relative_scores({"only": float("nan")}, tmp_path / "one.png")
    assert path.stat().st_size > 0


def test_env_labels():
    assert env_label("dmc:ball_in_cup-catch") == "ball_in_cup, catch"
    assert env_label("dmc:ball_in_cup-catch", latex=True) == r"ball\_in\_cup,~catch"
    assert env_label("twin:reacher") == "reacher (twin)"


def test_equal_relative_scores_get_a_readable_axis_and_curves_say_each_tasks_seeds(grid, tmp_path):
    import matplotlib.pyplot as plt

    from sslrl.experiments.plots import curves_figure, relative_scores_figure

    fig = relative_scores_figure({"a": 1e-16, "b": -1e-16})  # two agents with the same scores
    assert fig.axes[0].get_xlim() == (-1.0, 1.0) and fig.axes[0].get_title() == "all agents score the same"
    plt.close(fig)
    write_fake_run(grid, "drq", "dmc:walker-walk", 0, 7.0)  # one seed on a third task
    fig = curves_figure(load_grid(grid), n_resamples=50)
    titles = [ax.get_title() for ax in fig.axes[:3]]
    assert titles[0] == "cheetah, run (n=4 seeds)" and titles[2] == "walker, walk (n=1 seed)", titles
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["drq", "curl", "sac-aug-100"]
    plt.close(fig)
    write_fake_run(grid, "curl", "dmc:walker-walk", 0, 7.0)
    write_fake_run(grid, "curl", "dmc:walker-walk", 1, 7.0)
    fig = curves_figure(load_grid(grid), n_resamples=50)
    assert fig.axes[2].get_title() == "walker, walk (drq n=1, curl n=2)"
    plt.close(fig)


def test_a_partial_grid_and_a_smaller_budget_than_the_papers_are_said(grid, tmp_path, capsys):
    import json

    from sslrl.experiments.grid import MANIFEST

    manifest = json.loads((grid / MANIFEST).read_text())
    (grid / MANIFEST).write_text(json.dumps({**manifest, "seeds": [0, 1, 2, 3, 4]}))  # seed 4 never finished
    out = tmp_path / "report"
    assert main(["report", "--grid", str(grid), "--out", str(out), "--no-plots", "--against", "dmc6"]) == 0
    err = capsys.readouterr().err
    assert "note: partial grid: 24 of 30 runs finished (missing: drq dmc:cheetah-run seed 4" in err
    assert "note: budget: these runs trained 200 env steps, the paper's tab:DMC 100000" in err
    assert "note: seeds: 4 per task here, 10 in the paper's tab:DMC" in err
    assert (out / "results.md").read_text().startswith("> **Note**: partial grid")
    assert "budget: these runs trained 200" in (out / "paper_comparison.md").read_text()
    assert len(json.loads((out / "scores.json").read_text())["caveats"]) == 3
