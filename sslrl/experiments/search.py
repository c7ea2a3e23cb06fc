"""The ELo search: particle swarm optimisation (nevergrad) over SSL weights and two crop magnitudes.

Each generation asks the swarm for ``popsize`` particles, writes each as an agent preset, trains every
particle on every env and seed through the grid runner (so the backend spreads the runs and finished runs
are never redone), and tells the swarm each particle's fitness::

    fitness = mean over envs of POOL(final evaluation returns of all seeds x episodes) [/ reference score]

with POOL the authors' own: trim_mean(0.25) (IQM) for ELo-SAC and v2, the plain mean for v3 (its server's
trim_mean line is commented out). Agent overrides (a suite's ``agent:`` block, ``--set``) may not touch the
fields the particles set (crop magnitudes and kinds, the SSL losses and their scale): they would silently replace
every particle's searched values.

``state.json`` gets a record per finished generation. A resumed search rebuilds the optimiser by replaying
those records (same seed, same asks, the recorded fitness told back; nothing is re-evaluated) and then
continues; a generation that was cut short reuses its finished runs from disk.

PSO: ``nevergrad.families.ConfPSO(popsize=50, omega=0.5, phip=2, phig=2)``, the paper's population and
the authors' inertia and acceleration constants. Differences from the authors' own PSO: nevergrad has no
velocity clamp (theirs clips to +-0.1), draws initial velocities from N(0, 1) in its standardised space
(sigma = 1/6 of the unit box) instead of U(-0.1, 0.1), keeps positions inside [0, 1] (theirs may drift and
are clipped when decoded), and updates a generation at a time rather than asynchronously per result.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import nevergrad as ng
import numpy as np
from tqdm import tqdm

from sslrl.experiments.backends import Backend
from sslrl.experiments.grid import plan_grid, run_grid
from sslrl.experiments.runs import DEFAULT_RUNNER, write_json_atomic
from sslrl.experiments.search_space import SearchSpace, initial_positions, preset, searched_overrides, write_preset
from sslrl.experiments.stats import iqm
from sslrl.experiments.suites import Suite

CONFIG = "search.json"
STATE = "state.json"
PRESETS = "presets"
PSO_CONSTANTS = {"omega": 0.5, "phip": 2.0, "phig": 2.0}


class SearchFailed(RuntimeError):
    """A generation could not be evaluated; the search state is unchanged and the command can be rerun."""


class Swarm:
    """nevergrad's PSO over the unit cube, asked and told a whole generation at a time."""

    def __init__(self, dim: int, popsize: int = 50, seed: int = 0, initial: np.ndarray | None = None) -> None:
        param = ng.p.Array(shape=(dim,), lower=0.0, upper=1.0)
        param.random_state = np.random.RandomState(seed)  # every draw of the swarm comes from here
        self.popsize = popsize
        self.optimizer = ng.families.ConfPSO(popsize=popsize, **PSO_CONSTANTS)(param, budget=None,
                                                                                num_workers=popsize)
        initial = np.zeros((0, dim)) if initial is None else np.asarray(initial, dtype=float)
        if len(initial) > popsize:
            raise ValueError(f"{len(initial)} initial particles do not fit a population of {popsize}")
        # Suggestions are asked last-in first-out: push them backwards so particle i is initial[i]. PSO adds
        # them to its population when told, alongside the particles it sampled for the rest of generation 0.
        for x in initial[::-1]:
            self.optimizer.suggest(x)

    def ask(self) -> list[ng.p.Parameter]:
        return [self.optimizer.ask() for _ in range(self.popsize)]

    def tell(self, candidates: list[ng.p.Parameter], fitness: list[float]) -> None:
        for candidate, value in zip(candidates, fitness, strict=True):
            # A suggested particle enters through tell-not-asked, which records no personal best; without one
            # its first child would replace it as the personal best whatever its fitness.
            candidate.heritage.setdefault("best_parent", candidate)
            self.optimizer.tell(candidate, -float(value))  # nevergrad minimises


@dataclass
class SearchConfig:
    """Everything that defines a search; saved as search.json and checked on every resume."""

    variant: str
    losses: list[str]
    weight_scale: str
    init: str
    envs: list[str]
    seeds: list[int]
    popsize: int
    generations: int
    seed: int
    base: str
    train: dict[str, Any]
    """TrainConfig overrides of every run (the suite's protocol, image_size 116, ...)."""
    agent: dict[str, Any]
    """AgentConfig overrides of every run (the search batch size, ...)."""
    reference_scores: dict[str, float] = field(default_factory=dict)
    """Per-env divisors of the score; empty for the single-task searches."""
    magnitudes: list[int] = field(default_factory=lambda: [84, 116])
    top: int = 10
    pooling: str = "iqm"
    """iqm or mean over every seed's evaluation episodes pooled (SearchVariant.pooling)."""
    loss_params: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Per-loss head settings written into every particle's preset (SearchVariant.loss_params)."""

    @property
    def space(self) -> SearchSpace:
        return SearchSpace(tuple(self.losses), self.weight_scale, tuple(self.magnitudes))


POOLINGS = ("iqm", "mean")


def fitness(returns: dict[str, list[float]], reference: dict[str, float], pooling: str = "iqm") -> float:
    """Mean over envs of the pooled returns' IQM (or mean), each divided by its reference score (1 when none)."""
    if pooling not in POOLINGS:
        raise ValueError(f"pooling must be one of {POOLINGS}, got {pooling!r}")
    pool = iqm if pooling == "iqm" else np.mean
    return float(np.mean([float(pool(v)) / float(reference.get(env, 1.0)) for env, v in returns.items()]))


def check_overrides(cfg: SearchConfig) -> None:
    hits = searched_overrides(cfg.agent)
    if hits:
        raise ValueError(f"the search sets {', '.join(hits)} for every particle; remove them from the agent "
                         "overrides (--set or the suite's agent block), which would replace the searched values")


def _load_or_save_config(out: Path, cfg: SearchConfig) -> None:
    path = out / CONFIG
    mine = asdict(cfg)
    if path.is_file():
        saved = json.loads(path.read_text())
        # The generation count and the preset count may grow; everything else defines the swarm's history.
        diffs = [k for k in mine if k not in ("generations", "top") and saved.get(k) != mine[k]]
        if diffs:
            raise ValueError(f"{out} holds a search with other settings ({', '.join(diffs)}); "
                             "resume it with the same options or use another --out")
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(path, mine)


def load_state(out: str | Path) -> list[dict[str, Any]]:
    """The finished generations: each ``{"positions", "fitness", "scores"}``."""
    path = Path(out) / STATE
    return json.loads(path.read_text())["generations"] if path.is_file() else []


def _replay(swarm: Swarm, generations: list[dict[str, Any]]) -> None:
    for g, record in enumerate(generations):
        candidates = swarm.ask()
        asked = np.array([c.value for c in candidates])
        if not np.allclose(asked, np.array(record["positions"]), atol=1e-9):
            raise ValueError(f"replaying generation {g} of the saved search gives other particles than it recorded "
                             "(a different nevergrad version?); the saved runs stay valid, start a new --out")
        swarm.tell(candidates, record["fitness"])


def _generation_specs(cfg: SearchConfig, out: Path, g: int, positions: np.ndarray, keep_replay: bool) -> list:
    gen_dir = out / f"gen{g:03d}"
    space = cfg.space
    agents = []
    for i, x in enumerate(positions):
        particle = space.decode(x)
        path = write_preset(gen_dir / f"p{i:02d}.yaml",
                            preset(space, particle, cfg.base, f"{cfg.variant} generation {g} particle {i}",
                                   cfg.loss_params, cfg.train.get("image_size")),
                            comment=f"position: {[round(float(v), 6) for v in x]}")
        agents.append(str(path))
    suite = Suite(name=f"{cfg.variant}-gen{g:03d}", envs=list(cfg.envs), train=dict(cfg.train), agent=dict(cfg.agent))
    return plan_grid(suite, agents, list(cfg.seeds), gen_dir, keep_replay=keep_replay)


def run_search(cfg: SearchConfig, out: str | Path, backend: Backend, runner: str = DEFAULT_RUNNER,
               retries: int = 2, progress: bool = True, keep_replay: bool = False) -> list[dict[str, Any]]:
    """Run (or resume) the search up to ``cfg.generations``; returns every generation's record."""
    out = Path(out)
    check_overrides(cfg)
    _load_or_save_config(out, cfg)
    space = cfg.space
    swarm = Swarm(space.dim, cfg.popsize, cfg.seed, initial_positions(space, cfg.init)[:cfg.popsize])
    generations = load_state(out)
    _replay(swarm, generations)
    if generations and progress:
        tqdm.write(f"resumed {out} after generation {len(generations) - 1}")
    for g in range(len(generations), cfg.generations):
        candidates = swarm.ask()
        positions = np.array([c.value for c in candidates])
        specs = _generation_specs(cfg, out, g, positions, keep_replay)
        report = run_grid(specs, backend, runner=runner, retries=retries, progress=progress,
                          summary_dir=out / f"gen{g:03d}")
        if report.failed:
            lines = "\n".join(f"  {s.describe()}: {e}" for s, e in report.failed[:5])
            raise SearchFailed(f"generation {g}: {len(report.failed)} runs failed (errors in their error.log):\n"
                               f"{lines}\nfix the cause and rerun the same command: finished runs are kept")
        results = report.results()
        scores = [{env: [results[(f"p{i:02d}", env, s)]["score"] for s in cfg.seeds] for env in cfg.envs}
                  for i in range(cfg.popsize)]
        pooled = [{env: [float(r) for s in cfg.seeds for r in results[(f"p{i:02d}", env, s)]["returns"]]
                   for env in cfg.envs} for i in range(cfg.popsize)]
        values = [fitness(p, cfg.reference_scores, cfg.pooling) for p in pooled]
        swarm.tell(candidates, values)
        generations.append({"positions": positions.tolist(), "fitness": values, "scores": scores})
        write_json_atomic(out / STATE, {"generations": generations})
        best = write_presets(cfg, out, generations)
        if progress:
            i = int(np.argmax(values))
            tqdm.write(f"generation {g + 1}/{cfg.generations}: best {values[i]:.4g} (p{i:02d}); "
                       f"overall best {best['fitness']:.4g} (generation {best['generation']}, p{best['particle']:02d})")
    return generations


def ranked_particles(generations: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every evaluated particle, best first (ties: the earlier one)."""
    rows = [{"generation": g, "particle": i, "fitness": f, "position": record["positions"][i],
             "scores": record["scores"][i]}
            for g, record in enumerate(generations) for i, f in enumerate(record["fitness"])]
    return sorted(rows, key=lambda r: (-r["fitness"], r["generation"], r["particle"]))


def write_presets(cfg: SearchConfig, out: Path, generations: list[dict[str, Any]]) -> dict[str, Any]:
    """The ``cfg.top`` best particles as presets ``presets/top01.yaml`` ... (``best.yaml`` = top01), which
    ``--agent`` accepts. Returns the best particle's record."""
    space = cfg.space
    ranked = ranked_particles(generations)
    render = cfg.train.get("image_size")
    for rank, row in enumerate(ranked[:cfg.top], start=1):
        particle = space.decode(np.array(row["position"]))
        comment = (f"Written by `sslrl search` ({cfg.variant}): rank {rank}, generation {row['generation']}, "
                   f"particle {row['particle']}, fitness {row['fitness']:.6g}.\n"
                   + (f"The search rendered frames at {render} px: render_size {render} makes `sslrl train` and "
                      "`sslrl bench` do the same (their --image-size / --set-train image_size=N override it)."
                      if render else "The search rendered frames at the env's own size."))
        data = preset(space, particle, cfg.base, f"{cfg.variant} search rank {rank} (fitness {row['fitness']:.4g})",
                      cfg.loss_params, render)
        write_preset(out / PRESETS / f"top{rank:02d}.yaml", data, comment)
        if rank == 1:
            write_preset(out / PRESETS / "best.yaml", data, comment)
    return ranked[0]
