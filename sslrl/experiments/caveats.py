"""What a report must say before its numbers: a grid that is not complete, and budgets or seed counts that differ
from the paper's table it is compared with (a 240-step smoke grid next to the paper's 100k-step scores)."""

from __future__ import annotations

import itertools
import json
from pathlib import Path

from sslrl.experiments.grid import MANIFEST
from sslrl.experiments.results import GridResults


def run_steps(run_dir: Path) -> int | None:
    """The env steps a finished run trained: its config's budget, else its last evaluation's step."""
    import yaml

    config = run_dir / "config.yaml"
    if config.is_file():
        try:
            steps = (yaml.safe_load(config.read_text()) or {}).get("train", {}).get("steps")
            if isinstance(steps, int):
                return steps
        except (yaml.YAMLError, AttributeError):
            pass
    evals = run_dir / "eval.jsonl"
    if evals.is_file():
        steps = [json.loads(line).get("step") for line in evals.read_text().splitlines() if line.strip()]
        return max((s for s in steps if isinstance(s, int)), default=None)
    return None


def partial_grid(grid_dir: Path, results: GridResults) -> str | None:
    """The runs the grid's manifest lists and no result holds, as one sentence (None: the grid is complete)."""
    path = grid_dir / MANIFEST
    manifest = json.loads(path.read_text()) if path.is_file() else {}
    agents, envs, seeds = (manifest.get(k) or [] for k in ("agents", "envs", "seeds"))
    if not (agents and envs and seeds):
        return None
    expected = list(itertools.product(agents, envs, seeds))
    missing = [cell for cell in expected if cell not in results.run_dirs]
    if not missing:
        return None
    shown = ", ".join(f"{a} {e} seed {s}" for a, e, s in missing[:4]) + (" ..." if len(missing) > 4 else "")
    return (f"partial grid: {len(expected) - len(missing)} of {len(expected)} runs finished (missing: {shown}); "
            "the scores cover the finished runs only")


def budget_caveats(results: GridResults, paper_label: str, paper_steps: int | None, paper_seeds: int) -> list[str]:
    """How the grid's budgets and seed counts differ from the paper table's."""
    notes = []
    steps = sorted({s for s in (run_steps(p) for p in results.run_dirs.values()) if s is not None})
    if paper_steps is not None and steps and steps != [paper_steps]:
        ours = ", ".join(str(s) for s in steps)
        notes.append(f"budget: these runs trained {ours} env steps, the paper's {paper_label} {paper_steps}: the "
                     "scores are not comparable as equals")
    seeds = sorted({len(cell) for envs in results.scores.values() for cell in envs.values()})
    if seeds and seeds != [paper_seeds]:
        ours = f"{seeds[0]} to {seeds[-1]}" if len(seeds) > 1 else str(seeds[0])
        notes.append(f"seeds: {ours} per task here, {paper_seeds} in the paper's {paper_label}")
    return notes
