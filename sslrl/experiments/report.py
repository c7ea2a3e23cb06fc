"""``sslrl report``: a grid directory -> tables (Markdown, LaTeX), numbers (JSON) and figures (PNG)."""

from __future__ import annotations

import json
from pathlib import Path

from sslrl.experiments.caveats import budget_caveats, partial_grid
from sslrl.experiments.plots import plot_curves, plot_relative_scores
from sslrl.experiments.results import load_grid
from sslrl.experiments.tables import latex_table, markdown_table, score_table


def write_report(grid_dir: str | Path, out_dir: str | Path | None = None, plots: bool = True,
                 caption: str = "", against: str | None = None) -> dict[str, Path]:
    """Write ``results.md``, ``results.tex``, ``scores.json`` and (with plots) ``curves.png`` and
    ``relative_scores.png`` into ``out_dir`` (default ``<grid>/report``); returns the paths by kind.

    ``against``: "paper" (the paper table covering the grid's tasks) or a config/paper table name: also write
    ``paper_comparison.md`` and ``paper_comparison.json`` (ours next to the paper's, difference in paper stds)."""
    results = load_grid(grid_dir)
    out = Path(out_dir) if out_dir is not None else Path(grid_dir) / "report"
    out.mkdir(parents=True, exist_ok=True)
    table = score_table(results)
    partial = partial_grid(Path(grid_dir), results)
    caveats = [partial] if partial else []
    paper = None
    if against is not None:
        from sslrl.experiments.paper import best_paper_table, load_paper_table

        paper = best_paper_table(table.envs) if against == "paper" else load_paper_table(against)
        caveats += budget_caveats(results, paper.label, paper.steps, paper.seeds)
    notes = "".join(f"> **Note**: {c}\n" for c in caveats) + ("\n" if caveats else "")
    paths = {"markdown": out / "results.md", "latex": out / "results.tex", "json": out / "scores.json"}
    paths["markdown"].write_text(notes + markdown_table(table))
    paths["latex"].write_text(latex_table(table, caption=caption))
    paths["json"].write_text(json.dumps({
        "agents": table.agents, "envs": table.envs, "iqm": table.iqm, "std": table.std, "seeds": table.seeds,
        "relative_score": table.relative,
        "seed_scores": {a: {e: {str(s): v for s, v in cell.items()} for e, cell in envs.items()}
                        for a, envs in results.scores.items()},
        "caveats": caveats,
    }, indent=1))
    if paper is not None:
        from sslrl.experiments.paper import compare, comparison_markdown

        comparison = compare(table, paper)
        paths["paper_markdown"] = out / "paper_comparison.md"
        paths["paper_markdown"].write_text(notes + comparison_markdown(comparison))
        paths["paper_json"] = out / "paper_comparison.json"
        paths["paper_json"].write_text(json.dumps({"paper_table": paper.label, "paper_file": paper.name,
                                                   "rows": comparison.rows,
                                                   "not_in_paper": comparison.missing_agents,
                                                   "caveats": caveats}, indent=1))
    if plots:
        paths["curves"] = plot_curves(results, out / "curves.png")
        paths["relative_scores"] = plot_relative_scores(table.relative, out / "relative_scores.png")
    return paths
