"""Grids of seeds x environments x agents: plan the runs, run what is not done, retry what failed.

``plan_grid`` resolves every configuration up front (so a typo fails before hours of compute) and
``run_grid`` hands the runs that have no ``result.json`` to a backend. Re-running the same command resumes:
finished runs are skipped, interrupted ones continue from their checkpoint, failed ones are retried.
"""

from __future__ import annotations

import json
import traceback
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from sslrl.experiments.backends import Backend
from sslrl.experiments.runs import DEFAULT_RUNNER, RunSpec, config_conflicts, execute, read_result, run_dir
from sslrl.experiments.suites import Suite
from sslrl_core.config import AgentConfig, ConfigError, deep_merge, from_dict, load_agent_config
from sslrl_core.run_config import train_config_for

MANIFEST = "grid.json"
SUMMARY = "summary.json"
ERROR_LOG = "error.log"


def agent_label(agent: str) -> str:
    """The directory name of an agent: the preset name, or the stem of a YAML file."""
    path = Path(agent)
    return path.stem if path.suffix in (".yaml", ".yml") else agent


def check_magnitudes(agent_cfg: AgentConfig, image_size: int | None, label: str) -> None:
    """Crop windows larger than the stored frames fail inside every run: say so once, before starting."""
    if image_size is None:  # the env family's own size: the run itself checks it
        return
    for view_name in ("rl_aug", "ssl_aug"):
        view = getattr(agent_cfg, view_name)
        if view.kind in ("crop", "translate") and view.magnitude is not None and view.magnitude > image_size:
            raise ConfigError(f"agent {label}: {view_name}.magnitude {view.magnitude} exceeds the stored frame size "
                              f"{image_size}; pass --set-train image_size={view.magnitude} (the ELo searches "
                              "render at 116)")


def plan_grid(suite: Suite, agents: list[str], seeds: list[int], out: str | Path,
              agent_overrides: dict[str, Any] | None = None, train_overrides: dict[str, Any] | None = None,
              keep_replay: bool = False) -> list[RunSpec]:
    """Every (seed, env, agent) run of the grid, seeds outermost so a partial grid covers every cell."""
    labels = [agent_label(a) for a in agents]
    if len(set(labels)) != len(labels):
        raise ConfigError(f"agents {agents} give duplicate directory names {labels}")
    if not seeds:
        raise ConfigError("a grid needs at least one seed")
    agent_cfgs = {}
    for agent, label in zip(agents, labels, strict=True):
        agent_cfgs[label] = asdict(load_agent_config(agent, deep_merge(suite.agent, agent_overrides or {})))
    specs = []
    for seed in seeds:
        for env in suite.envs:
            # One torch thread per run by default: the pool runs one run per core.
            shared = {"num_threads": 1, **suite.train, **(train_overrides or {}), "env": env, "seed": seed}
            for agent, label in zip(agents, labels, strict=True):
                # A preset owns its render size (ELo-SACv3 116, DrQ 84) and seed steps unless the suite or
                # --set-train sets them: the same resolution as `sslrl train` and the learner node.
                train = asdict(train_config_for(shared, agent_cfgs[label]))
                check_magnitudes(from_dict(AgentConfig, agent_cfgs[label]), train["image_size"], label)
                specs.append(RunSpec(env=env, agent=agent, label=label, seed=seed,
                                     out_dir=str(run_dir(Path(out), label, env, seed)), train=train,
                                     agent_config=agent_cfgs[label], keep_replay=keep_replay))
    return specs


def write_manifest(out: str | Path, suite: Suite, specs: list[RunSpec]) -> None:
    """Record the grid's agents, envs and seeds (in order) for ``sslrl report``; merges with earlier calls."""
    path = Path(out) / MANIFEST
    old = json.loads(path.read_text()) if path.is_file() else {}

    def union(key: str, new: list[Any]) -> list[Any]:
        merged = list(old.get(key, []))
        merged += [x for x in new if x not in merged]
        return merged

    manifest = {"suite": suite.name, "envs": union("envs", suite.envs),
                "agents": union("agents", list(dict.fromkeys(s.label for s in specs))),
                "seeds": union("seeds", list(dict.fromkeys(s.seed for s in specs))),
                "reference_scores": {**old.get("reference_scores", {}), **suite.reference_scores}}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(manifest, indent=1))


@dataclass
class GridReport:
    skipped: list[RunSpec] = field(default_factory=list)
    """Runs that were already complete."""
    finished: list[tuple[RunSpec, dict[str, Any]]] = field(default_factory=list)
    failed: list[tuple[RunSpec, str]] = field(default_factory=list)
    """Runs that failed on every attempt, with their last error."""

    def results(self) -> dict[tuple[str, str, int], dict[str, Any]]:
        out = {spec.key: read_result(spec.out_dir) for spec in self.skipped}
        out.update({spec.key: result for spec, result in self.finished})
        return out

    def summary_line(self) -> str:
        total = len(self.skipped) + len(self.finished) + len(self.failed)
        line = f"{total} runs: {len(self.skipped)} already done, {len(self.finished)} finished now"
        return line + (f", {len(self.failed)} FAILED" if self.failed else "")


def check_conflicts(specs: list[RunSpec]) -> None:
    """Refuse to mix settings in one directory: a finished run would be reported under options it never had."""
    conflicts = [(s, c) for s in specs for c in [config_conflicts(s)] if c]
    if conflicts:
        spec, diffs = conflicts[0]
        raise ValueError(f"{spec.out_dir} holds a run with other settings ({'; '.join(diffs[:4])}) and "
                         f"{len(conflicts) - 1} more such runs; use another --out or the same options")


def _error_text(exc: BaseException) -> str:
    return "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))


def run_grid(specs: list[RunSpec], backend: Backend, runner: str = DEFAULT_RUNNER, retries: int = 2,
             progress: bool = True, summary_dir: str | Path | None = None) -> GridReport:
    """Run every spec without a result; each failure is retried up to ``retries`` more times, resuming from
    the run's checkpoint. Errors go to the run's ``error.log``; ``summary.json`` lists what failed."""
    check_conflicts(specs)
    report = GridReport()
    todo = []
    for spec in specs:
        (report.skipped if read_result(spec.out_dir) is not None else todo).append(spec)
    attempts = {spec.key: 1 for spec in todo}
    jobs: dict[int, RunSpec] = {}
    with tqdm(total=len(todo), unit="run", disable=not progress, dynamic_ncols=True, desc="grid") as bar:
        for spec in todo:
            jobs[backend.submit(execute, runner, spec)] = spec
        while backend.pending():
            job, outcome = backend.next_done()
            spec = jobs.pop(job)
            if isinstance(outcome, BaseException):
                Path(spec.out_dir).mkdir(parents=True, exist_ok=True)
                with open(Path(spec.out_dir) / ERROR_LOG, "a") as fh:
                    fh.write(f"--- attempt {attempts[spec.key]}\n{_error_text(outcome)}")
                message = (str(outcome).strip().splitlines() or [type(outcome).__name__])[-1]
                if attempts[spec.key] <= retries:
                    attempts[spec.key] += 1
                    _say(progress, f"retrying {spec.describe()} (attempt {attempts[spec.key]}): {message}")
                    jobs[backend.submit(execute, runner, spec)] = spec
                    continue
                report.failed.append((spec, f"{type(outcome).__name__}: {message}"))
                _say(progress, f"FAILED {spec.describe()} after {attempts[spec.key]} attempts: {message} "
                               f"(see {Path(spec.out_dir) / ERROR_LOG})")
            else:
                report.finished.append((spec, outcome))
                _say(progress, f"done {spec.describe()}: return {outcome['score']:.1f} in {outcome['wall_s']:.0f} s")
            bar.update(1)
    if summary_dir is not None:
        _write_summary(Path(summary_dir), report)
    return report


def _say(progress: bool, line: str) -> None:
    if progress:
        tqdm.write(line)


def _write_summary(out: Path, report: GridReport) -> None:
    out.mkdir(parents=True, exist_ok=True)
    summary = {"summary": report.summary_line(),
               "failed": [{"run": s.describe(), "dir": s.out_dir, "error": e} for s, e in report.failed]}
    (out / SUMMARY).write_text(json.dumps(summary, indent=1))
