"""The paper's published results (``config/paper/*.yaml``) next to a grid's: ``sslrl report --against paper``.

Every cell the grid and a paper table share gets our IQM and seed std, the paper's IQM and std, and the
difference in units of the paper's std, ``z = (ours - paper) / paper_std``: |z| < 1 is within one published
standard deviation over seeds. The paper table is the one whose tasks cover most of the grid's (tab:DMC for dmc6,
tab:harder for dmc-hard, tab:Atari for atari7) unless one is named.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from sslrl.experiments.tables import ScoreTable, env_label
from sslrl_core.config import CONFIG_ROOT, ConfigError

PAPER_DIR = CONFIG_ROOT / "paper"
# Files of config/paper/ that hold score tables (the others hold search results and figure readings).
SCORE_TABLES = ("dmc6", "dmc-hard", "atari7")


@dataclass
class PaperTable:
    name: str
    """File stem in config/paper/ (dmc6, dmc-hard, atari7)."""
    label: str
    """The paper's table label (tab:DMC, ...)."""
    envs: list[str]
    iqm: dict[str, dict[str, float]]
    std: dict[str, dict[str, float]]
    paper_names: dict[str, str]
    seeds: int
    steps: int | None = None
    """The training budget of every run of the table (env steps), where the file says."""


def load_paper_table(name: str, paper_dir: Path = PAPER_DIR) -> PaperTable:
    path = Path(name) if Path(name).suffix in (".yaml", ".yml") else paper_dir / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"no paper table {name!r}; known: {', '.join(SCORE_TABLES)} (or a YAML file)")
    data = yaml.safe_load(path.read_text())
    try:
        iqm = {a: {e: float(c["iqm"]) for e, c in row["scores"].items()} for a, row in data["agents"].items()}
        std = {a: {e: float(c["std"]) for e, c in row["scores"].items()} for a, row in data["agents"].items()}
        names = {a: str(row.get("paper_name", a)) for a, row in data["agents"].items()}
        return PaperTable(path.stem, str(data["table"]), list(data["envs"]), iqm, std, names, int(data["seeds"]),
                          int(data["steps"]) if data.get("steps") is not None else None)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"{path}: not a paper score table ({exc!r}); it needs table, envs, seeds and "
                          "agents.NAME.scores.ENV.{iqm, std}") from exc


def best_paper_table(envs: list[str], paper_dir: Path = PAPER_DIR) -> PaperTable:
    """The score table that covers most of ``envs``."""
    tables = [load_paper_table(n, paper_dir) for n in SCORE_TABLES if (paper_dir / f"{n}.yaml").is_file()]
    best = max(tables, key=lambda t: len(set(t.envs) & set(envs)), default=None)
    if best is None or not set(best.envs) & set(envs):
        raise ConfigError(f"no paper table covers the grid's tasks {envs}; the paper's tables cover "
                          f"{sorted({e for t in tables for e in t.envs})}")
    return best


@dataclass
class Comparison:
    paper: PaperTable
    rows: list[dict[str, Any]]
    """One per shared (agent, env): ours_iqm, ours_std, ours_seeds, paper_iqm, paper_std, z."""
    missing_agents: list[str]
    """Our agents the paper table has no row for."""


def compare(table: ScoreTable, paper: PaperTable) -> Comparison:
    rows = []
    for agent in table.agents:
        if agent not in paper.iqm:
            continue
        for env in table.envs:
            if env not in table.iqm[agent] or env not in paper.iqm[agent]:
                continue
            ours, p_iqm, p_std = table.iqm[agent][env], paper.iqm[agent][env], paper.std[agent][env]
            z = (ours - p_iqm) / p_std if p_std > 0 else float("nan")
            rows.append({"agent": agent, "paper_name": paper.paper_names[agent], "env": env, "ours_iqm": ours,
                         "ours_std": table.std[agent][env], "ours_seeds": table.seeds[agent][env],
                         "paper_iqm": p_iqm, "paper_std": p_std, "z": z})
    return Comparison(paper, rows, [a for a in table.agents if a not in paper.iqm])


def _fmt(x: float) -> str:
    if not math.isfinite(x):
        return "n/a"
    return f"{x:.1f}" if abs(x) >= 1 or x == 0 else f"{x:.3g}"


def comparison_markdown(comp: Comparison) -> str:
    lines = [f"Ours against the paper's {comp.paper.label} ({comp.paper.seeds} seeds); "
             "z = (ours - paper) / paper std.", "",
             "| Agent | Task | Ours (IQM ± std, seeds) | Paper (IQM ± std) | Difference | z |",
             "|:---|:---|---:|---:|---:|---:|"]
    for r in comp.rows:
        lines.append(f"| {r['agent']} | {env_label(r['env'])} | {_fmt(r['ours_iqm'])} ± {_fmt(r['ours_std'])} "
                     f"({r['ours_seeds']}) | {_fmt(r['paper_iqm'])} ± {_fmt(r['paper_std'])} | "
                     f"{r['ours_iqm'] - r['paper_iqm']:+.1f} | {r['z']:+.2f} |")
    if not comp.rows:
        lines.append("| (no agent and task in common) | | | | | |")
    if comp.missing_agents:
        lines += ["", f"Not in {comp.paper.label}: {', '.join(comp.missing_agents)}."]
    return "\n".join(lines) + "\n"
