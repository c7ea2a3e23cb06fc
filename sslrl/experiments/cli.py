"""``sslrl bench``, ``sslrl report`` and ``sslrl search``: argument parsing and the calls behind it."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sslrl.experiments.backends import BACKENDS, make_backend
from sslrl.experiments.runs import DEFAULT_RUNNER
from sslrl.experiments.search_space import VARIANTS
from sslrl.experiments.suites import available_suites, load_suite
from sslrl_core.config import deep_merge, parse_overrides


def _add_execution(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("execution")
    g.add_argument("--backend", choices=BACKENDS, default="local",
                   help="local: a process pool on this machine (default); ray: a Ray cluster")
    g.add_argument("--address", help="Ray cluster address (auto, HOST:PORT, ray://HOST:PORT); without it "
                                     "--backend ray starts a local Ray instance. Cluster nodes need this project "
                                     "installed and the output directory on a shared filesystem")
    g.add_argument("--workers", type=int, help="parallel runs on this machine (default: the number of cores; "
                                               "0 runs in this process, for debugging). With a local Ray "
                                               "instance: its CPU count")
    g.add_argument("--gpus-per-run", type=float, default=0.0, help="Ray: GPUs each run reserves (e.g. 0.25)")
    g.add_argument("--retries", type=int, default=2, help="extra attempts of a failed run (each resumes)")
    g.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a field of every agent, e.g. --set batch_size=128")
    g.add_argument("--set-train", action="append", default=[], metavar="KEY=VALUE",
                   help="override a training field of every run, e.g. --set-train steps=50000 "
                        "--set-train device=cuda")
    g.add_argument("--keep-replay", action="store_true",
                   help="keep each finished run's replay buffer (by default only unfinished runs keep theirs)")
    g.add_argument("--runner", default=DEFAULT_RUNNER,
                   help="MODULE:FUNCTION that executes one run (default: a Workspace training run)")
    g.add_argument("--quiet", action="store_true", help="no progress bar or per-run lines")


def _backend(args: argparse.Namespace):
    return make_backend(args.backend, workers=args.workers, address=args.address, gpus_per_run=args.gpus_per_run)


def _seeds(args: argparse.Namespace) -> list[int]:
    if args.seeds < 1:
        raise ValueError("--seeds must be >= 1")
    return list(range(args.first_seed, args.first_seed + args.seeds))


def add_bench(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("bench", help="train a grid of agents x suite tasks x seeds (resumable)",
                       description="Run every (agent, task, seed) of a suite; rerun the same command to resume: "
                                   "finished runs are skipped, interrupted ones continue from their checkpoint.")
    p.add_argument("--suite", required=True, help=f"suite name ({', '.join(available_suites())}) or a YAML file")
    p.add_argument("--agents", help="comma-separated presets or YAML files, e.g. drq,curl,elo-sac-v3 (default: the "
                                    "suite's own agents, e.g. paper-robot's five)")
    p.add_argument("--seeds", type=int, default=10, help="number of seeds (default 10, as in the paper)")
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--out", help="grid directory (default runs/<suite>)")
    _add_execution(p)
    p.set_defaults(func=cmd_bench, interrupt_hint="rerun the same command to resume")


def cmd_bench(args: argparse.Namespace) -> int:
    from sslrl.experiments.grid import check_conflicts, plan_grid, run_grid, write_manifest

    suite = load_suite(args.suite)
    if args.agents is None and not suite.agents:
        raise ValueError(f"--agents is required: suite {suite.name!r} names no agents of its own")
    agents = suite.agents if args.agents is None else [a.strip() for a in args.agents.split(",") if a.strip()]
    if not agents:
        raise ValueError("--agents is empty")
    out = Path(args.out or Path("runs") / suite.name)
    specs = plan_grid(suite, agents, _seeds(args), out, agent_overrides=parse_overrides(args.set),
                      train_overrides=parse_overrides(args.set_train), keep_replay=args.keep_replay)
    check_conflicts(specs)
    write_manifest(out, suite, specs)
    with _backend(args) as backend:
        report = run_grid(specs, backend, runner=args.runner, retries=args.retries, progress=not args.quiet,
                          summary_dir=out)
    print(f"{out}: {report.summary_line()}")
    for spec, error in report.failed:
        print(f"  FAILED {spec.describe()}: {error} (see {Path(spec.out_dir) / 'error.log'})", file=sys.stderr)
    if report.failed:
        print("rerun the same command to retry the failed runs; finished runs are kept", file=sys.stderr)
    return 1 if report.failed else 0


def add_report(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("report", help="tables (Markdown, LaTeX) and plots (PNG) from a grid directory",
                       description="IQM and standard deviation over seeds per task and agent, the Relative Score, "
                                   "evaluation curves with 95% bootstrap bands.")
    p.add_argument("--grid", required=True, help="directory written by `sslrl bench`")
    p.add_argument("--out", help="where to write the report (default <grid>/report)")
    p.add_argument("--caption", default="", help="LaTeX table caption")
    p.add_argument("--no-plots", action="store_true")
    p.add_argument("--against", metavar="paper|TABLE",
                   help="also compare with the paper's published scores: 'paper' picks the table covering the "
                        "grid's tasks (config/paper/: dmc6, dmc-hard, atari7), or name one; the difference is "
                        "given in units of the paper's standard deviation")
    p.set_defaults(func=cmd_report)


def cmd_report(args: argparse.Namespace) -> int:
    from sslrl.experiments.report import write_report

    paths = write_report(args.grid, args.out, plots=not args.no_plots, caption=args.caption, against=args.against)
    for note in json.loads(paths["json"].read_text()).get("caveats", []):
        print(f"note: {note}", file=sys.stderr)
    print(paths["markdown"].read_text())
    if "paper_markdown" in paths:
        print(paths["paper_markdown"].read_text())
    for kind, path in paths.items():
        print(f"{kind}: {path}")
    return 0


def add_search(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("search", help="ELo: particle swarm search over SSL weights and crop magnitudes",
                       description="Evolve the SSL loss weights and the two crop magnitudes (paper: ELo-SAC, v2, "
                                   "v3). The state is saved after every generation; rerun the same command to "
                                   "resume. The best particles are written as presets to <out>/presets/.")
    p.add_argument("--variant", choices=sorted(VARIANTS), default="elo-sac-v3")
    p.add_argument("--out", required=True, help="search directory")
    p.add_argument("--suite", help="suite giving the training protocol and reference scores (default: dmc6)")
    p.add_argument("--envs", help="comma-separated envs to search on (default: the variant's)")
    p.add_argument("--seeds", type=int, help="seeds per particle and env (default: the variant's, 5 or 3)")
    p.add_argument("--first-seed", type=int, default=0)
    p.add_argument("--popsize", type=int, help="particles per generation (default 50)")
    p.add_argument("--generations", type=int, help="default: the paper's 15 (ELo-SAC), 45 (v2), 25 (v3)")
    p.add_argument("--batch-size", type=int, help="batch size of the search runs (default: 128, v3 64)")
    p.add_argument("--seed", type=int, default=0, help="seed of the swarm")
    p.add_argument("--top", type=int, default=10, help="number of best particles written as presets")
    _add_execution(p)
    p.set_defaults(func=cmd_search, interrupt_hint="rerun the same command to resume")


def cmd_search(args: argparse.Namespace) -> int:
    from sslrl.experiments.search import SearchConfig, SearchFailed, run_search, write_presets

    variant = VARIANTS[args.variant]
    for name in ("popsize", "generations", "top"):
        value = getattr(args, name)
        if value is not None and value < (2 if name == "popsize" else 1):
            raise ValueError(f"--{name} must be >= {2 if name == 'popsize' else 1}, got {value}")
    suite = load_suite(args.suite or variant.suite)
    envs = [e.strip() for e in args.envs.split(",")] if args.envs else list(variant.envs)
    reference = {}
    if variant.normalise:
        missing = [e for e in envs if e not in suite.reference_scores]
        if missing:
            raise ValueError(f"{args.variant} normalises by reference scores, suite {suite.name} has none for "
                             f"{missing}")
        reference = {e: float(suite.reference_scores[e]) for e in envs}
    if args.seeds is None:
        args.seeds = variant.seeds
    magnitudes = [84, 116]
    # Frames are stored at the largest crop the search may ask for, as the authors' scripts do (116 px).
    train = deep_merge({**suite.train, "image_size": magnitudes[1]}, parse_overrides(args.set_train))
    agent = deep_merge({**suite.agent, "batch_size": args.batch_size or variant.batch_size}, parse_overrides(args.set))
    cfg = SearchConfig(variant=variant.name, losses=list(variant.losses), weight_scale=variant.weight_scale,
                       init=variant.init, envs=envs, seeds=_seeds(args), popsize=args.popsize or variant.popsize,
                       generations=args.generations or variant.generations, seed=args.seed, base=variant.base,
                       train=train, agent=agent, reference_scores=reference, magnitudes=magnitudes, top=args.top,
                       pooling=variant.pooling,
                       loss_params={name: dict(params) for name, params in variant.loss_params})
    out = Path(args.out)
    try:
        with _backend(args) as backend:
            generations = run_search(cfg, out, backend, runner=args.runner, retries=args.retries,
                                     progress=not args.quiet, keep_replay=args.keep_replay)
    except SearchFailed as exc:
        print(f"sslrl search: {exc}", file=sys.stderr)
        return 1
    best = write_presets(cfg, out, generations)
    print(f"{out}: {len(generations)} generations; best fitness {best['fitness']:.6g} "
          f"(generation {best['generation']}, particle {best['particle']}); preset {out / 'presets' / 'best.yaml'}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    add_bench(sub)
    add_report(sub)
    add_search(sub)


def main(argv: list[str] | None = None) -> int:
    """``python -m sslrl.experiments CMD``: these subcommands alone, with ``sslrl``'s error handling."""
    import os

    from sslrl.cli import run_command

    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = argparse.ArgumentParser(prog="sslrl", description="Experiments at scale (also under `sslrl`).")
    sub = parser.add_subparsers(dest="command", required=True)
    add_parsers(sub)
    return run_command(parser.parse_args(argv))
