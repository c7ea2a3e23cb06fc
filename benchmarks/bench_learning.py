"""Learning claims a CPU can afford, judged from the run logs: every curve has a claim (a mean evaluation return
to reach by, or at, an env step), and the script exits 1 when a claim fails.

Each run is one real training run (the Workspace of `sslrl train`, ``--deterministic``, seeded), evaluated only
after its seed steps (``first_eval``: an evaluation inside the seed steps would score the random initial policy).
The verdict of a run is read back from its directory, not from memory: ``eval.jsonl`` (the curve),
``train.jsonl`` (episode returns) and ``first_reward.json`` (the first env step that earned a reward, written by
an observer of the run; for logs without it, the end of the first rewarded training episode bounds it). Writes
``learning.json`` (runs, verdicts, wall and CPU times) and ``learning.png`` (the curves, the claims as markers,
the published DrQ curve for reference) and prints the verdict lines and a JSON summary.

Budgets (``--budget``, comma-separated; ``make bench-learning`` runs ``state,reduced``):

- ``state``: state SAC (preset state-sac with hidden 128, batch 128, lr 1e-3, log-std [-10, 2], inputs scaled
  from the state space's bounds) on the twin reacher's state (``obs_mode=state``: tip and cube xyz, no
  rendering), 8k env steps, 1,000 seed steps, 5 evaluation episodes every 1k steps from 2k; claim: a mean
  evaluation return of 150 by 8k steps, as the CI test (tests/sim_twin/test_reacher_learnable.py, whose header
  has its measured curves over seeds). The hidden 1024 / batch 1024 preset did not reach its first evaluation
  in 12 min at load 8-30.
- ``reduced`` (measured 2026-12-15, before runs were deterministic): SAC-Aug(100) on cartpole-swingup, 12k env
  steps (1,500 agent steps at action repeat 8, the first 500 seed steps), batch 32, 5 episodes every 2k env
  steps from 6k; claim: 100 by 10k (the measured seed read 131 at 6k, 180.6 at 8k, 159.3 at 10k).
- ``pixel-easy`` (the lead's pixel runs, issue 29 item 3; budget to be confirmed by their measurement):
  SAC-Aug(100) and SAC-NoAug on ``twin:reacher_easy`` (two 100x100 views, frame stack 1, action repeat 1),
  10k env steps, 1,000 seed steps, batch 32, alpha_lr 1e-3, 5 episodes every 1k from 2k; claim for SAC-Aug(100):
  100 at the final step; SAC-NoAug is reported, not judged (the paper's finding is that it fails).
- ``full`` (not measured): cartpole-swingup 24k env steps, batch 128, 500 seed steps, every 4k from 8k;
  the twin reacher (pixels) 6k steps, batch 64, every 1k from 2k; SAC-Aug(100) and SAC-NoAug each; claims only on
  cartpole (SAC-Aug(100): 150 by 24k, as DrQ's published 182 +- 48 at 16k).
- ``tiny``: a few hundred steps at 40 px: checks that the script works; its claims (a mean of at least the
  worst possible return) cannot tell learning from not learning.

``--judge DIR`` reads the runs of the chosen budgets from DIR (``DIR/<agent>/<env>``, as this script lays them
out, or ``DIR/<agent>``) and judges them without training: how pixel runs trained elsewhere are judged, e.g.
``--budget pixel-easy --judge runs/pixel-easy``.

``--diagnose-twin`` also measures, without learning, how often the twin reacher pays its reward under uniform
random actions (the seed-step policy), what the reward needs geometrically, and how much a fresh SAC-Aug(100)
actor explores (its log-std, asked from the actor).

Measured here (2-core machine shared with other jobs, one torch thread, seed 0):

- ``state`` (2026-12-23, hidden 128 / batch 128 / lr 1e-3, load 5-15): PASS, 150 first reached at 5k; curve
  -0.20, 3.80, 110.71, 193.99, 193.99, 193.99, 194.39 at 2k-8k; first reward at env step 1077; 133 s wall,
  84 s CPU.
- ``pixel-easy`` (``--judge docs/learning/pixel-easy``, the runs of the README's figure): PASS for SAC-Aug(100),
  164.76 at 10k (first over 100 at 3k); SAC-NoAug reported (no claim): 155.16 at 10k, under SAC-Aug(100) at 7
  of the 9 evaluations from 2k.

- ``tiny`` with ``--diagnose-twin 3`` (2026-12-23, load 20-55): the script trains, judges and plots; 13 min wall,
  23 s CPU. The ``state`` budget could not be run to the end at that load (a state-SAC process got ~3 % of a core:
  2,000 env steps of hidden 64 / batch 512 took 520 s wall); its figures are still to be measured.
- ``--diagnose-twin 30`` (2026-12-15): uniform random actions earn the reward on 0.87 % of steps (8 of 30
  episodes); the success region is a 24.4 mm disk (7 % of the action area) in the lowest 12.5 mm of a 110 mm
  height range, 100 mm (>= 6 full steps) below the start pose.

Usage: python benchmarks/bench_learning.py --out runs/bench-learning [--budget state,reduced,...]
       [--runs AGENT@ENV,...] [--threads 1] [--judge DIR] [--diagnose-twin [EPISODES]]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from sslrl.envs import env_factory  # noqa: E402
from sslrl_core.config import TrainConfig, load_agent_config  # noqa: E402
from sslrl_core.workspace import Workspace  # noqa: E402

FIRST_REWARD = "first_reward.json"


@dataclass(frozen=True)
class Claim:
    """A learning claim on one curve: the mean evaluation return reaches ``threshold`` by ``step`` (some
    evaluation at or before it), or ``at`` it (the evaluation at that step)."""

    threshold: float
    step: int
    when: str = "by"

    def describe(self) -> str:
        return f"mean eval return >= {self.threshold:g} {self.when} env step {self.step}"


@dataclass(frozen=True)
class RunSpec:
    """One training run of a budget. Steps are env steps except ``seed_steps`` (agent steps, as TrainConfig)."""

    agent: str
    env: str
    steps: int
    seed_steps: int
    eval_every: int
    first_eval: int
    eval_episodes: int
    batch_size: int
    claim: Claim | None = None
    hidden_dim: int | None = None
    image_size: int | None = None
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    agent_overrides: dict[str, Any] = field(default_factory=dict)

    @property
    def key(self) -> str:
        return f"{self.agent}@{self.env}"


def _pixel_twin(agent: str, claim: Claim | None, **extra: Any) -> RunSpec:
    base = dict(agent=agent, env="twin:reacher", steps=6000, seed_steps=1000, eval_every=1000, first_eval=2000,
                eval_episodes=5, batch_size=64)
    return RunSpec(**{**base, **extra, "claim": claim})


BUDGETS: dict[str, list[RunSpec]] = {
    "state": [RunSpec("state-sac", "twin:reacher", steps=8000, seed_steps=1000, eval_every=1000, first_eval=2000,
                      eval_episodes=5, batch_size=128, hidden_dim=128, env_kwargs={"obs_mode": "state"},
                      agent_overrides={"actor_lr": 1e-3, "critic_lr": 1e-3, "alpha_lr": 1e-3},
                      claim=Claim(150.0, 8000))],
    "reduced": [RunSpec("sac-aug-100", "dmc:cartpole-swingup", steps=12_000, seed_steps=500, eval_every=2000,
                        first_eval=6000, eval_episodes=5, batch_size=32, claim=Claim(100.0, 10_000))],
    "pixel-easy": [
        _pixel_twin("sac-aug-100", Claim(100.0, 10_000, "at"), env="twin:reacher_easy", steps=10_000, batch_size=32,
                    agent_overrides={"alpha_lr": 1e-3}),
        _pixel_twin("sac-noaug", None, env="twin:reacher_easy", steps=10_000, batch_size=32,
                    agent_overrides={"alpha_lr": 1e-3}),
    ],
    "full": [
        RunSpec("sac-aug-100", "dmc:cartpole-swingup", steps=24_000, seed_steps=500, eval_every=4000, first_eval=8000,
                eval_episodes=5, batch_size=128, claim=Claim(150.0, 24_000)),
        RunSpec("sac-noaug", "dmc:cartpole-swingup", steps=24_000, seed_steps=500, eval_every=4000, first_eval=8000,
                eval_episodes=5, batch_size=128),
        _pixel_twin("sac-aug-100", None),
        _pixel_twin("sac-noaug", None),
    ],
    "tiny": [
        RunSpec("sac-aug-100", "dmc:cartpole-swingup", steps=400, seed_steps=25, eval_every=200, first_eval=400,
                eval_episodes=2, batch_size=8, hidden_dim=32, image_size=40, env_kwargs={"time_limit": 2},
                claim=Claim(0.0, 400)),
        RunSpec("sac-aug-100", "twin:reacher", steps=120, seed_steps=40, eval_every=60, first_eval=60,
                eval_episodes=2, batch_size=8, hidden_dim=32, image_size=40, env_kwargs={"episode_steps": 30},
                claim=Claim(-0.031, 120)),
        RunSpec("state-sac", "twin:reacher", steps=120, seed_steps=40, eval_every=60, first_eval=60,
                eval_episodes=2, batch_size=16, hidden_dim=16, env_kwargs={"obs_mode": "state", "episode_steps": 30},
                claim=Claim(-0.031, 120)),
    ],
}

# Published reference at the same env steps: DrQ on cartpole-swingup (denisyarats/drq, data/dmc_planet_bench.csv,
# 10 seeds, batch 512, 10 evaluation episodes): mean and std over seeds of the evaluation return.
PUBLISHED = {
    "dmc:cartpole-swingup": {"source": "DrQ, denisyarats/drq data/dmc_planet_bench.csv (10 seeds)",
                             "steps": [0, 16_000, 32_000], "mean": [17.8, 182.0, 274.4], "std": [8.0, 48.2, 25.3]},
}


# --- running ------------------------------------------------------------------------------------------------
class FirstReward:
    """A transition observer of the run: the first env step whose reward was positive, saved in the run directory."""

    def __init__(self, run_dir: Path, action_repeat: int) -> None:
        self.path = run_dir / FIRST_REWARD
        self.action_repeat = action_repeat
        self.env_steps = 0
        self.first: int | None = None
        self.rewarded_steps = 0

    def on_reset(self, obs: Any, info: dict[str, Any]) -> None:
        return None

    def on_step(self, action: Any, reward: float, next_obs: Any, terminated: bool, truncated: bool,
                info: dict[str, Any]) -> None:
        self.env_steps += self.action_repeat
        if reward > 0:
            self.rewarded_steps += 1
            if self.first is None:
                self.first = self.env_steps

    def close(self) -> None:
        self.path.write_text(json.dumps({"first_rewarded_env_step": self.first,
                                         "rewarded_agent_steps": self.rewarded_steps, "env_steps": self.env_steps}))


def check_spec(spec: RunSpec) -> None:
    """Refuse a budget that would evaluate inside the seed steps (action repeat taken as the env family's)."""
    repeat = 8 if spec.env == "dmc:cartpole-swingup" else (1 if spec.env.startswith("twin:") else None)
    first = spec.first_eval or spec.eval_every
    if repeat is not None and first <= spec.seed_steps * repeat:
        raise SystemExit(f"bench_learning: {spec.key}: the first evaluation (env step {first}) lies inside the "
                         f"{spec.seed_steps * repeat} seed env steps")


def run_dir_for(out: Path, spec: RunSpec) -> Path:
    return out / spec.agent / spec.env.replace(":", "_")


def train_run(spec: RunSpec, out: Path, threads: int, seed: int) -> dict[str, Any]:
    overrides: dict[str, Any] = {"batch_size": spec.batch_size, **spec.agent_overrides}
    if spec.hidden_dim is not None:
        overrides["hidden_dim"] = spec.hidden_dim
    size = spec.image_size
    if size is not None and spec.agent != "sac-noaug":  # tiny budget: crops that fit 40 px frames
        overrides["rl_aug"] = overrides["ssl_aug"] = {"magnitude": size, "out_size": size - 8}
    elif size is not None:
        overrides["rl_aug"] = overrides["ssl_aug"] = {"out_size": size - 8}
    agent_cfg = load_agent_config(spec.agent, overrides)
    train_cfg = TrainConfig(env=spec.env, seed=seed, steps=spec.steps, seed_steps=spec.seed_steps,
                            image_size=size if size is not None else agent_cfg.render_size, fast_render=True,
                            eval_every=spec.eval_every, first_eval=spec.first_eval, eval_episodes=spec.eval_episodes,
                            checkpoint_every=10**9, num_threads=threads, device="cpu", save_buffer=False,
                            deterministic=True, env_kwargs=dict(spec.env_kwargs))
    run_dir = run_dir_for(out, spec)
    t0, cpu0 = time.time(), _cpu_s()
    workspace = Workspace(train_cfg, agent_cfg, env_factory(train_cfg), run_dir, progress=False)
    workspace.observers.append(FirstReward(run_dir, workspace.action_repeat))
    workspace.train()
    return {"wall_s": round(time.time() - t0, 1), "cpu_s": round(_cpu_s() - cpu0, 1)}


def _cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


# --- judging ------------------------------------------------------------------------------------------------
def _jsonl(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.is_file() else []


def _seed_env_steps(run_dir: Path, spec: RunSpec) -> int:
    """The seed steps in env steps, from the run's own config.yaml (its seed steps and action repeat)."""
    import yaml

    config = run_dir / "config.yaml"
    if config.is_file():
        saved = yaml.safe_load(config.read_text())
        return int(saved["train"]["seed_steps"]) * int(saved.get("env", {}).get("action_repeat", 1))
    return spec.seed_steps


def judge(run_dir: Path, spec: RunSpec) -> dict[str, Any]:
    """The verdict of one run from its logs: its curve, when it first earned a reward, when it first met the
    claim's threshold, the evaluations (if any) inside the seed steps, and whether the claim holds."""
    evals = _jsonl(run_dir / "eval.jsonl")
    episodes = [r for r in _jsonl(run_dir / "train.jsonl") if "episode_return" in r]
    curve = [(int(e["step"]), float(e["mean_return"])) for e in evals]
    seed_env = _seed_env_steps(run_dir, spec)
    verdict: dict[str, Any] = {"run": spec.key, "run_dir": str(run_dir), "curve": curve,
                               "seed_env_steps": seed_env,
                               "evaluations_inside_seed_steps": [s for s, _ in curve if s <= seed_env]}
    first_reward = run_dir / FIRST_REWARD
    if first_reward.is_file():
        verdict["first_rewarded_env_step"] = json.loads(first_reward.read_text())["first_rewarded_env_step"]
        verdict["first_reward_from"] = "observer"
    else:  # a run this script did not train: the end of the first episode that beat the all-penalty return
        floor = min((r["episode_return"] for r in episodes), default=None)
        first = next((r["step"] for r in episodes if floor is not None and r["episode_return"] > floor + 1e-9), None)
        verdict["first_rewarded_env_step"] = first
        verdict["first_reward_from"] = "train.jsonl (end of the first episode above the lowest return)"
    if episodes:
        verdict["train_episode_returns"] = {"count": len(episodes), "max": max(r["episode_return"] for r in episodes)}
    claim = spec.claim
    if claim is None:
        verdict.update(claim=None, passed=None)
        return verdict
    over = next((s for s, m in curve if s > seed_env and m >= claim.threshold), None)
    verdict["claim"] = claim.describe()
    verdict["first_evaluation_over_threshold"] = over
    if not curve:
        verdict.update(passed=False, why=f"no evaluation in {run_dir / 'eval.jsonl'}")
    elif claim.when == "at":
        at = dict(curve).get(claim.step)
        verdict["passed"] = at is not None and at >= claim.threshold
        verdict["why"] = f"no evaluation at step {claim.step}" if at is None else f"{at:.2f} at step {claim.step}"
    else:
        verdict["passed"] = over is not None and over <= claim.step
        verdict["why"] = (f"first reached at step {over}" if over is not None else
                          f"best {max(m for _, m in curve):.2f} by step {curve[-1][0]}")
    return verdict


def verdict_line(v: dict[str, Any]) -> str:
    state = {True: "PASS", False: "FAIL", None: "REPORT"}[v["passed"]]
    curve = ", ".join(f"{s}: {m:.2f}" for s, m in v["curve"])
    claim = f"{v['claim']} ({v['why']}); " if v["claim"] else ""
    inside = v["evaluations_inside_seed_steps"]
    warning = f"; evaluations inside the seed steps (ignored): {inside}" if inside else ""
    return (f"{state} {v['run']}: {claim}first reward at env step {v['first_rewarded_env_step']}; "
            f"first evaluation over the threshold: {v.get('first_evaluation_over_threshold')}; curve {curve}{warning}")


# --- the twin's reward under random actions -----------------------------------------------------------------
def diagnose_twin(episodes: int, seed: int = 0, task: str = "reacher", **task_kwargs: Any) -> dict[str, Any]:
    """How often uniform random actions earn the twin reacher's reward, what the reward needs geometrically, and
    how much a fresh SAC-Aug(100) actor explores; ``task_kwargs`` are ReacherConfig fields."""
    from sim_twin.reacher_env import make_env

    env = make_env(task, seed=seed, obs_mode="state", **task_kwargs)  # no rendering: only the reward is counted
    reacher = env.unwrapped.task
    twin = env.unwrapped.twin
    cfg = reacher.config
    rng = np.random.default_rng(seed)
    successes, min_dist = [], []
    t0 = time.time()
    for ep in range(episodes):
        env.reset(seed=seed + ep)
        hits, best = 0, np.inf
        for _ in range(cfg.episode_steps):
            _, reward, terminated, truncated, _ = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
            best = min(best, reacher.distance_mm(twin))
            hits += reward > 0
            if terminated or truncated:
                break
        successes.append(int(hits))
        min_dist.append(best)
    random_wall = time.time() - t0
    env.close()
    floor = reacher.tip_box(twin).low[2]
    cube_centre_z = twin.table_height_mm + twin.cube_size_mm / 2
    start_z = reacher.start_mm(twin)[2]
    vertical_gap = floor - cube_centre_z
    radius_at_floor = float(np.sqrt(max(cfg.distance_threshold_mm**2 - vertical_gap**2, 0.0)))
    xy_area = float(np.prod(np.subtract(cfg.move_box_mm.high[:2], cfg.move_box_mm.low[:2])))
    return {
        "task": task, "episodes": episodes, "steps_per_episode": cfg.episode_steps, "wall_s": random_wall,
        "random_policy": {
            "success_steps_per_episode_mean": float(np.mean(successes)),
            "episodes_with_any_success": int(sum(s > 0 for s in successes)),
            "success_step_fraction": float(np.sum(successes) / (episodes * cfg.episode_steps)),
            "min_distance_mm_median": float(np.median(min_dist)),
        },
        "initial_sac_policy": initial_policy(task, seed),
        "geometry": {
            "threshold_mm": cfg.distance_threshold_mm, "max_step_mm": cfg.max_step_mm,
            "start_height_above_floor_mm": float(start_z - floor),
            "tip_floor_above_cube_centre_mm": float(vertical_gap),
            "success_radius_at_floor_mm": radius_at_floor,
            "success_height_band_mm": float(cfg.distance_threshold_mm - vertical_gap),
            "success_disk_share_of_action_area": float(np.pi * radius_at_floor**2 / xy_area),
            "min_steps_from_start_to_floor_band": int(np.ceil(
                (start_z - floor - (cfg.distance_threshold_mm - vertical_gap)) / cfg.max_step_mm)),
        },
    }


def initial_policy(task: str, seed: int, frames: int = 16) -> dict[str, Any]:
    """A fresh SAC-Aug(100) actor on the twin's first frames: the size of its moves and its std, as the actor itself
    computes them (``Actor.forward`` returns the squashed log-std), so a change of the actor shows up here."""
    import torch

    from sim_twin.reacher_env import make_env
    from sslrl_core.sac import SACAgent

    rng = np.random.default_rng(seed)
    env = make_env(task, seed=seed, image_size=100, fast_render=True)
    obs, _ = env.reset(seed=seed)
    observations = [obs] + [env.step(rng.uniform(-1, 1, 3).astype(np.float32))[0] for _ in range(frames - 1)]
    env.close()
    agent_cfg = load_agent_config("sac-aug-100")
    agent = SACAgent(agent_cfg, observations[0].shape, 3, seed=seed)
    with torch.no_grad():
        x = agent._prep(agent.rl_aug.eval_view(torch.as_tensor(np.stack(observations))))
        mean_action, _, log_std = agent.actor(x, deterministic=True)
    std = log_std.exp()
    return {"abs_tanh_mu_mean": float(mean_action.abs().mean()), "std_median": float(std.median()),
            "std_max": float(std.max()), "log_std_bounds": [agent.actor.log_std_min, agent.actor.log_std_max]}


# --- the figure ---------------------------------------------------------------------------------------------
def plot(results: list[dict[str, Any]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = list(dict.fromkeys(r["env"] for r in results))
    fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 3.6), squeeze=False)
    for ax, env in zip(axes[0], envs, strict=True):
        for r in (r for r in results if r["env"] == env):
            evals = r["evaluations"]
            steps = [e["step"] for e in evals]
            mean = np.array([e["mean_return"] for e in evals])
            std = np.array([e["std_return"] for e in evals])
            (line,) = ax.plot(steps, mean, marker="o", label=f"{r['agent']} (batch {r['spec']['batch_size']})")
            ax.fill_between(steps, mean - std, mean + std, alpha=0.2, color=line.get_color())
            claim = r["spec"]["claim"]
            if claim:
                ax.plot([claim["step"]], [claim["threshold"]], marker="v", color=line.get_color(), markersize=9,
                        linestyle="none", label=f"claim: {claim['threshold']:g} {claim['when']} {claim['step']}")
        ref = PUBLISHED.get(env)
        if ref:
            ax.errorbar(ref["steps"], ref["mean"], yerr=ref["std"], fmt="k--", capsize=3, label="DrQ published")
        ax.set_title(env)
        ax.set_xlabel("env steps")
        ax.set_ylabel("evaluation return")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# --- main ---------------------------------------------------------------------------------------------------
def select_runs(budgets: list[str], runs: str | None) -> list[RunSpec]:
    specs = [spec for name in budgets for spec in BUDGETS[name]]
    if runs:
        wanted = [r.strip() for r in runs.split(",") if r.strip()]
        unknown = sorted(set(wanted) - {s.key for s in specs})
        if unknown:
            raise SystemExit(f"bench_learning: no run {unknown} in budget(s) {budgets}; "
                             f"known: {sorted(s.key for s in specs)}")
        specs = [s for s in specs if s.key in wanted]
    return specs


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="directory for the runs, learning.json and learning.png")
    parser.add_argument("--budget", default="state", help=f"comma-separated budgets: {', '.join(BUDGETS)}")
    parser.add_argument("--runs", help="comma-separated AGENT@ENV of the chosen budgets (default: all of them)")
    parser.add_argument("--threads", type=int, default=1, help="torch threads per run (runs are deterministic)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--judge", metavar="DIR", help="judge the runs already in DIR instead of training them")
    parser.add_argument("--diagnose-twin", type=int, nargs="?", const=20, default=0, metavar="EPISODES",
                        help="also measure the twin reacher's reward under random actions (default 20 episodes)")
    parser.add_argument("--diagnose-only", action="store_true", help="only the twin diagnosis, no training runs")
    args = parser.parse_args(argv)
    budgets = [b.strip() for b in args.budget.split(",") if b.strip()]
    unknown = sorted(set(budgets) - set(BUDGETS))
    if unknown:
        raise SystemExit(f"bench_learning: unknown budget(s) {unknown}; known: {', '.join(BUDGETS)}")
    specs = [] if args.diagnose_only else select_runs(budgets, args.runs)
    for spec in specs:
        check_spec(spec)
    out = Path(args.out)
    source = Path(args.judge) if args.judge else out
    if not args.judge and out.exists() and any(out.iterdir()):
        raise SystemExit(f"bench_learning: {out} is not empty; choose another --out (or --judge {out})")
    out.mkdir(parents=True, exist_ok=True)
    report: dict[str, Any] = {"budgets": budgets, "threads": args.threads, "seed": args.seed, "published": PUBLISHED,
                              "runs": []}
    if args.diagnose_twin or args.diagnose_only:
        report["twin_diagnosis"] = diagnose_twin(args.diagnose_twin or 20, args.seed)
    for spec in specs:
        times = {} if args.judge else train_run(spec, out, args.threads, args.seed)
        run_dir = run_dir_for(source, spec)
        if args.judge and not run_dir.is_dir() and (source / spec.agent / "eval.jsonl").is_file():
            run_dir = source / spec.agent  # a run trained by hand with --out DIR/AGENT
        verdict = judge(run_dir, spec)
        report["runs"].append({"agent": spec.agent, "env": spec.env, "spec": asdict(spec), **times,
                               "evaluations": _jsonl(run_dir / "eval.jsonl"), "verdict": verdict})
        print(verdict_line(verdict) + (f"; {times['wall_s']} s wall, {times['cpu_s']} s CPU" if times else ""),
              flush=True)
        (out / "learning.json").write_text(json.dumps(report, indent=1))  # partial results survive a kill
    if report["runs"]:
        report["plot"] = str(plot(report["runs"], out / "learning.png"))
    (out / "learning.json").write_text(json.dumps(report, indent=1))
    failed = [r["verdict"]["run"] for r in report["runs"] if r["verdict"]["passed"] is False]
    summary = {k: v for k, v in report.items() if k not in ("runs", "published")}
    summary["verdicts"] = [verdict_line(r["verdict"]) for r in report["runs"]]
    summary["failed"] = failed
    print(json.dumps(summary, indent=1))
    if failed:
        print(f"bench_learning: learning claim(s) failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
