"""Result tables in the paper's layout (tab:DMC, tab:harder): one row per agent, one "IQM ± std" column per
task in suite order, the Relative Score last; the best value of each column in bold."""

from __future__ import annotations

import math
from dataclasses import dataclass

from sslrl.experiments.results import GridResults
from sslrl.experiments.stats import iqm, relative_scores, seed_std


@dataclass
class ScoreTable:
    agents: list[str]
    envs: list[str]
    iqm: dict[str, dict[str, float]]
    std: dict[str, dict[str, float]]
    seeds: dict[str, dict[str, int]]
    relative: dict[str, float]


def score_table(results: GridResults) -> ScoreTable:
    iqms: dict[str, dict[str, float]] = {}
    stds: dict[str, dict[str, float]] = {}
    seeds: dict[str, dict[str, int]] = {}
    for agent in results.agents:
        iqms[agent], stds[agent], seeds[agent] = {}, {}, {}
        for env in results.envs:
            x = results.seed_scores(agent, env)
            if x.size:
                iqms[agent][env], stds[agent][env], seeds[agent][env] = float(iqm(x)), seed_std(x), int(x.size)
    return ScoreTable(results.agents, results.envs, iqms, stds, seeds, relative_scores(iqms, results.envs))


def env_label(env: str, latex: bool = False) -> str:
    """``dmc:ball_in_cup-catch`` -> ``ball_in_cup, catch`` (the paper's headers); other families name themselves."""
    family, _, task = env.partition(":")
    if family == "dmc" and "-" in task:
        domain, name = task.split("-", 1)
        text = f"{domain},~{name}" if latex else f"{domain}, {name}"
    else:
        text = f"{task} ({family})"
    return text.replace("_", r"\_") if latex else text


def _num(x: float) -> str:
    if not math.isfinite(x):
        return "n/a"
    # One decimal as in tab:DMC; three significant digits for small scores (tab:harder's hopper: 0.033).
    return f"{x:.1f}" if abs(x) >= 1 or x == 0 else f"{x:.3g}"


def _best(values: dict[str, float]) -> str | None:
    finite = {k: v for k, v in values.items() if math.isfinite(v)}
    return max(finite, key=finite.__getitem__) if finite else None


def _cells(table: ScoreTable, pm: str, bold: str) -> list[list[str]]:
    best = {e: _best({a: table.iqm[a][e] for a in table.agents if e in table.iqm[a]}) for e in table.envs}
    best_rel = _best(table.relative) if len(table.agents) > 1 else None
    rows = []
    for agent in table.agents:
        row = []
        for env in table.envs:
            if env not in table.iqm[agent]:
                row.append("--")
                continue
            cell = f"{_num(table.iqm[agent][env])} {pm} {_num(table.std[agent][env])}"
            row.append(bold.format(cell) if best[env] == agent else cell)
        rel = table.relative[agent]
        rel_text = f"{rel:.3f}" if math.isfinite(rel) else "n/a"
        row.append(bold.format(rel_text) if agent == best_rel else rel_text)
        rows.append(row)
    return rows


def _seed_note(table: ScoreTable) -> str:
    counts = [n for a in table.agents for n in table.seeds[a].values()]
    span = f"{min(counts)}" if min(counts) == max(counts) else f"{min(counts)}-{max(counts)}"
    return f"IQM ± standard deviation over {span} seeds; Relative Score as in the paper (sample std across agents)."


def markdown_table(table: ScoreTable) -> str:
    header = ["Agent", *[env_label(e) for e in table.envs], "Relative Score"]
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join([":---", *["---:"] * (len(header) - 1)]) + "|"]
    for agent, cells in zip(table.agents, _cells(table, "±", "**{}**"), strict=True):
        lines.append("| " + " | ".join([agent, *cells]) + " |")
    return "\n".join(lines) + "\n\n" + _seed_note(table) + "\n"


def latex_table(table: ScoreTable, caption: str = "", label: str = "tab:results") -> str:
    def esc(text: str) -> str:
        return text.replace("_", r"\_")

    cols = "r|" + "c" * len(table.envs) + "|c"
    header = [r"\textbf{Agent}", *[env_label(e, latex=True) for e in table.envs], r"Relative~Score"]
    out = [r"\begin{table}[ht]", rf"\caption{{{caption or esc(_seed_note(table))}}}", rf"\label{{{label}}}",
           r"\centering", rf"\begin{{tabular}}{{{cols}}}", r"\toprule", " & ".join(header) + r" \\", r"\midrule"]
    for agent, cells in zip(table.agents, _cells(table, r"$\pm$", r"\textbf{{{}}}"), strict=True):
        out.append(" & ".join([rf"\textbf{{{esc(agent)}}}", *cells]) + r" \\")
    out += [r"\bottomrule", r"\end{tabular}", r"\end{table}"]
    return "\n".join(out) + "\n"

