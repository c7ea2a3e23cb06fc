"""Read a grid directory back: final scores per (agent, env, seed) and evaluation curves.

The grid's ``grid.json`` gives the order of agents and envs (the paper's column order); runs found on disk
that it does not list are appended in sorted order, so a directory assembled by hand also reports.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from sslrl.experiments.grid import MANIFEST
from sslrl.experiments.runs import RESULT


@dataclass
class GridResults:
    agents: list[str]
    envs: list[str]
    scores: dict[str, dict[str, dict[int, float]]]
    """scores[agent][env][seed]: mean return of the final evaluation."""
    run_dirs: dict[tuple[str, str, int], Path] = field(default_factory=dict)
    reference_scores: dict[str, float] = field(default_factory=dict)

    def seed_scores(self, agent: str, env: str) -> np.ndarray:
        cell = self.scores.get(agent, {}).get(env, {})
        return np.array([cell[s] for s in sorted(cell)], dtype=float)

    def curves(self, agent: str, env: str) -> tuple[np.ndarray, np.ndarray]:
        """(steps, returns[seed, step]) over the evaluation steps that every finished seed logged."""
        per_seed = []
        for (a, e, _seed), path in sorted(self.run_dirs.items()):
            if a == agent and e == env:
                per_seed.append({r["step"]: r["mean_return"] for r in _read_jsonl(path / "eval.jsonl")})
        if not per_seed:
            return np.zeros(0, dtype=int), np.zeros((0, 0))
        steps = sorted(set.intersection(*(set(c) for c in per_seed)))
        return np.array(steps, dtype=int), np.array([[c[s] for s in steps] for c in per_seed], dtype=float)


def _read_jsonl(path: Path) -> list[dict[str, Any]]:
    if not path.is_file():
        return []
    records = []
    for line in path.read_text().splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:  # a torn last line of a killed run
            continue
    return records


def load_grid(out: str | Path) -> GridResults:
    out = Path(out)
    if not out.is_dir():
        raise FileNotFoundError(f"no grid directory {out}")
    manifest_path = out / MANIFEST
    manifest = json.loads(manifest_path.read_text()) if manifest_path.is_file() else {}
    scores: dict[str, dict[str, dict[int, float]]] = {}
    run_dirs: dict[tuple[str, str, int], Path] = {}
    for path in sorted(out.glob(f"*/*/seed*/{RESULT}")):
        result = json.loads(path.read_text())
        agent, env, seed = result["label"], result["env"], int(result["seed"])
        scores.setdefault(agent, {}).setdefault(env, {})[seed] = float(result["score"])
        run_dirs[(agent, env, seed)] = path.parent
    if not scores:
        raise FileNotFoundError(f"{out} holds no finished runs (no */*/seed*/{RESULT})")
    found_envs = sorted({e for a in scores.values() for e in a})
    listed_agents, listed_envs = manifest.get("agents", []), manifest.get("envs", [])
    agents = [a for a in listed_agents if a in scores] + sorted(set(scores) - set(listed_agents))
    envs = [e for e in listed_envs if e in found_envs] + [e for e in found_envs if e not in listed_envs]
    return GridResults(agents=agents, envs=envs, scores=scores, run_dirs=run_dirs,
                       reference_scores=manifest.get("reference_scores", {}))
