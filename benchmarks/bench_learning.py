"""Learning evidence a CPU can afford: SAC-Aug(100) and SAC-NoAug on cartpole-swingup and on the twin reacher.

Each (agent, env) is one real training run (the Workspace of `sslrl train`), evaluated with several episodes at
several points; the script writes ``learning.json`` (every evaluation's returns, wall times, the budget) and
``learning.png`` (mean +- std of the evaluation returns against env steps, the published DrQ curve for
reference), and prints the JSON summary.

Budgets (``--budget``):

- ``full`` (estimated 45-50 min on 2 free cores, the four runs one after another with 2 torch threads; not yet
  measured, the machine was shared):
  cartpole-swingup: 24k env steps (3,000 agent steps at action repeat 8), batch 128, 1,000 seed steps, an
  evaluation of 5 episodes every 4k env steps; twin reacher: 6k env steps (action repeat 1), batch 64, 1,000 seed
  steps, 5 episodes every 1k steps. hidden 1024, 100 px render and the rest as the presets.
- ``reduced``: cartpole-swingup only, SAC-Aug(100), 12k env steps (1,500 agent steps, the first 500 seed steps, so
  1,000 updates), batch 32, 5 evaluation episodes every 2k env steps (what a shared machine could afford).
- ``tiny``: a few hundred steps of each run at 40 px (checks that the script works, shows nothing).

``--diagnose-twin`` also measures, without learning, how often the twin reacher pays its reward: uniform random
actions (the seed-step policy), and the geometry the reward needs (start pose, floor, threshold).

Measured here (2026-12-15, the 2-core machine shared with other jobs at load 8-17, one torch thread, seed 0):

- ``reduced`` SAC-Aug(100) on cartpole-swingup, 25 min: evaluation (5 episodes) 4.0 at 2k env steps, 4.9 at 4k
  (seed steps end at 4k), 131.0 at 6k, 180.6 at 8k, 159.3 at 10k, 37.8 at 12k; training episodes up to 207.
  It learns (DrQ's published 10-seed curve: 182 +- 48 at 16k), then collapses at batch 32 on this one seed.
- ``reduced`` SAC-Aug(100) on the twin reacher (2k steps, 1,000 updates at batch 32, 8.5 min): every evaluation
  -0.2 (never in reach); the 1,000 seed steps held no rewarded step at all, the 5 learning episodes one.
- ``--diagnose-twin 30``: uniform random actions earn the reward on 0.87 % of steps (8 of 30 episodes, 1.7
  steps per episode); the success region is a 24.4 mm disk (7 % of the action area) in the lowest 12.5 mm of a
  110 mm height range, 100 mm (>= 6 full steps) below the start pose; a fresh SAC actor moves with
  |tanh mu| ~ 0.09 and sigma ~ 0.014 (15 mm x 0.09 = 1.3 mm per step), so exploration all but stops once the seed
  steps end.

Usage: python benchmarks/bench_learning.py --out runs/bench-learning [--budget full|reduced|tiny]
       [--runs sac-aug-100@dmc:cartpole-swingup,...] [--threads 2] [--diagnose-twin]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

from sslrl.envs import env_factory  # noqa: E402
from sslrl_core.config import TrainConfig, load_agent_config  # noqa: E402
from sslrl_core.workspace import Workspace  # noqa: E402

AGENTS = ("sac-aug-100", "sac-noaug")
ENVS = ("dmc:cartpole-swingup", "twin:reacher")

BUDGETS: dict[str, dict[str, dict[str, Any]]] = {
    "full": {
        "dmc:cartpole-swingup": {"steps": 24_000, "batch_size": 128, "seed_steps": 1000, "eval_every": 4000,
                                 "eval_episodes": 5},
        "twin:reacher": {"steps": 6000, "batch_size": 64, "seed_steps": 1000, "eval_every": 1000,
                         "eval_episodes": 5},
    },
    "reduced": {
        "dmc:cartpole-swingup": {"steps": 12_000, "batch_size": 32, "seed_steps": 500, "eval_every": 2000,
                                 "eval_episodes": 5},
        "twin:reacher": {"steps": 2000, "batch_size": 32, "seed_steps": 1000, "eval_every": 500,
                         "eval_episodes": 3},
    },
    "tiny": {
        "dmc:cartpole-swingup": {"steps": 400, "batch_size": 8, "seed_steps": 25, "eval_every": 200,
                                 "eval_episodes": 2, "image_size": 40, "hidden_dim": 32,
                                 "env_kwargs": {"time_limit": 2}},
        "twin:reacher": {"steps": 120, "batch_size": 8, "seed_steps": 40, "eval_every": 60, "eval_episodes": 2,
                         "image_size": 40, "hidden_dim": 32, "env_kwargs": {"episode_steps": 30}},
    },
}
REDUCED_RUNS = ("sac-aug-100@dmc:cartpole-swingup",)

# Published reference at the same env steps: DrQ on cartpole-swingup (denisyarats/drq, data/dmc_planet_bench.csv,
# 10 seeds, batch 512, 10 evaluation episodes): mean and std over seeds of the evaluation return.
PUBLISHED = {
    "dmc:cartpole-swingup": {"source": "DrQ, denisyarats/drq data/dmc_planet_bench.csv (10 seeds)",
                             "steps": [0, 16_000, 32_000], "mean": [17.8, 182.0, 274.4], "std": [8.0, 48.2, 25.3]},
}


def _run_one(agent: str, env: str, budget: dict[str, Any], out: Path, threads: int, seed: int) -> dict[str, Any]:
    overrides: dict[str, Any] = {"batch_size": budget["batch_size"]}
    size = budget.get("image_size")
    if "hidden_dim" in budget:
        overrides["hidden_dim"] = budget["hidden_dim"]
    if size is not None and agent != "sac-noaug":  # tiny budget: crops that fit 40 px frames
        overrides["rl_aug"] = overrides["ssl_aug"] = {"magnitude": size, "out_size": size - 8}
    elif size is not None:
        overrides["rl_aug"] = overrides["ssl_aug"] = {"out_size": size - 8}
    agent_cfg = load_agent_config(agent, overrides)
    train_cfg = TrainConfig(env=env, seed=seed, steps=budget["steps"], seed_steps=budget["seed_steps"],
                            image_size=size if size is not None else agent_cfg.render_size, fast_render=True,
                            eval_every=budget["eval_every"], eval_episodes=budget["eval_episodes"],
                            checkpoint_every=10**9, num_threads=threads, device="cpu", save_buffer=False,
                            env_kwargs=dict(budget.get("env_kwargs", {})))
    run_dir = out / agent / env.replace(":", "_")
    t0 = time.time()
    workspace = Workspace(train_cfg, agent_cfg, env_factory(train_cfg), run_dir, progress=False)
    summary = workspace.train()
    wall = time.time() - t0
    evals = [{"step": e["step"], "mean": e["mean_return"], "std": e["std_return"], "returns": e["returns"]}
             for e in workspace.eval_history]
    train_returns = [json.loads(line) for line in (run_dir / "train.jsonl").read_text().splitlines() if line]
    episode_returns = [r["episode_return"] for r in train_returns if "episode_return" in r]
    return {"agent": agent, "env": env, "seed": seed, "budget": budget, "wall_s": wall,
            "env_steps": summary["env_steps"], "evaluations": evals,
            "final": evals[-1]["mean"] if evals else None,
            "train_episode_returns": {"count": len(episode_returns),
                                      "max": max(episode_returns) if episode_returns else None,
                                      "last5_mean": float(np.mean(episode_returns[-5:])) if episode_returns else None}}


def diagnose_twin(episodes: int, seed: int = 0, **task_kwargs: Any) -> dict[str, Any]:
    """How often uniform random actions earn the twin reacher's reward, and what the reward needs geometrically;
    ``task_kwargs`` are ReacherConfig fields (e.g. distance_threshold_mm=40, start_mm=(200, 0, 45))."""
    from sim_twin.reacher_env import make_env

    env = make_env("reacher", seed=seed, image_size=8, fast_render=True, **task_kwargs)
    task = env.unwrapped.task
    twin = env.unwrapped.twin
    cfg = task.config
    rng = np.random.default_rng(seed)
    successes, min_dist, first_hit = [], [], []
    t0 = time.time()
    for ep in range(episodes):
        env.reset(seed=seed + ep)
        hits, best, first = 0, np.inf, None
        for t in range(cfg.episode_steps):
            _, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 3).astype(np.float32))
            dist = task.distance_mm(twin)
            best = min(best, dist)
            if reward > 0:
                hits += 1
                first = t if first is None else first
            if terminated or truncated:
                break
        successes.append(hits)
        min_dist.append(best)
        first_hit.append(first)
    random_wall = time.time() - t0
    # A fresh SAC-Aug(100) actor on the first observations: how much it explores once the seed steps end.
    import torch

    from sslrl_core.sac import SACAgent

    probe_env = make_env("reacher", seed=seed, image_size=100, fast_render=True)
    obs, _ = probe_env.reset(seed=seed)
    frames = [obs] + [probe_env.step(rng.uniform(-1, 1, 3).astype(np.float32))[0] for _ in range(15)]
    probe_env.close()
    agent_cfg = load_agent_config("sac-aug-100")
    torch.manual_seed(seed)
    agent = SACAgent(agent_cfg, frames[0].shape, 3, seed=seed)
    with torch.no_grad():
        x = agent.rl_aug.eval_view(torch.as_tensor(np.stack(frames))).float().div(255.0)
        mu, log_std = agent.actor.policy(agent.actor.encoder(x)).chunk(2, dim=-1)
        log_std = agent_cfg.actor_log_std_min + 0.5 * (agent_cfg.actor_log_std_max
                                                       - agent_cfg.actor_log_std_min) * (torch.tanh(log_std) + 1)
    initial_policy = {"abs_tanh_mu_mean": float(torch.tanh(mu).abs().mean()),
                      "std_median": float(log_std.exp().median()), "std_max": float(log_std.exp().max()),
                      "log_std_bounds": [agent_cfg.actor_log_std_min, agent_cfg.actor_log_std_max]}
    floor = task.tip_box(twin).low[2]
    cube_centre_z = twin.table_height_mm + twin.cube_size_mm / 2
    start_z = task.start_mm(twin)[2]
    vertical_gap = floor - cube_centre_z
    radius_at_floor = float(np.sqrt(max(cfg.distance_threshold_mm**2 - vertical_gap**2, 0.0)))
    xy_area = float(np.prod(np.subtract(cfg.move_box_mm.high[:2], cfg.move_box_mm.low[:2])))
    area_ratio = np.pi * radius_at_floor**2 / xy_area
    return {
        "episodes": episodes, "steps_per_episode": cfg.episode_steps, "wall_s": random_wall,
        "random_policy": {
            "success_steps_per_episode_mean": float(np.mean(successes)),
            "episodes_with_any_success": int(sum(s > 0 for s in successes)),
            "success_step_fraction": float(np.sum(successes) / (episodes * cfg.episode_steps)),
            "min_distance_mm_median": float(np.median(min_dist)),
            "min_distance_mm_per_episode": [round(float(d), 1) for d in min_dist],
        },
        "initial_sac_policy": initial_policy,
        "geometry": {
            "threshold_mm": cfg.distance_threshold_mm, "max_step_mm": cfg.max_step_mm,
            "start_height_above_floor_mm": float(start_z - floor),
            "tip_floor_above_cube_centre_mm": float(vertical_gap),
            "success_radius_at_floor_mm": radius_at_floor,
            "success_height_band_mm": float(cfg.distance_threshold_mm - vertical_gap),
            "success_disk_share_of_action_area": float(area_ratio),
            "min_steps_from_start_to_floor_band": int(np.ceil((start_z - floor - (cfg.distance_threshold_mm
                                                                                  - vertical_gap))
                                                              / cfg.max_step_mm)),
        },
    }


def plot(results: list[dict[str, Any]], path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    envs = list(dict.fromkeys(r["env"] for r in results))
    fig, axes = plt.subplots(1, len(envs), figsize=(5 * len(envs), 3.6), squeeze=False)
    for ax, env in zip(axes[0], envs, strict=True):
        for r in (r for r in results if r["env"] == env):
            steps = [e["step"] for e in r["evaluations"]]
            mean = np.array([e["mean"] for e in r["evaluations"]])
            std = np.array([e["std"] for e in r["evaluations"]])
            ax.plot(steps, mean, marker="o", label=f"{r['agent']} (batch {r['budget']['batch_size']})")
            ax.fill_between(steps, mean - std, mean + std, alpha=0.2)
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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, help="directory for the runs, learning.json and learning.png")
    parser.add_argument("--budget", choices=sorted(BUDGETS), default="full")
    parser.add_argument("--runs", help="comma-separated AGENT@ENV (default: all four; reduced: SAC-Aug cartpole)")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--diagnose-twin", type=int, nargs="?", const=20, default=0, metavar="EPISODES",
                        help="also measure the twin reacher's reward under random actions (default 20 episodes)")
    parser.add_argument("--diagnose-only", action="store_true", help="only the twin diagnosis, no training runs")
    args = parser.parse_args()
    out = Path(args.out)
    if out.exists() and any(out.iterdir()):
        raise SystemExit(f"bench_learning: {out} is not empty; choose another --out")
    if args.diagnose_only:
        runs = []
        args.diagnose_twin = args.diagnose_twin or 20
    elif args.runs:
        runs = [tuple(r.split("@", 1)) for r in args.runs.split(",")]
    elif args.budget == "reduced":
        runs = [tuple(r.split("@", 1)) for r in REDUCED_RUNS]
    else:
        runs = [(a, e) for e in ENVS for a in AGENTS]
    for _agent, env in runs:
        if env not in BUDGETS[args.budget]:
            raise SystemExit(f"bench_learning: no {args.budget} budget for {env}; known: {sorted(BUDGETS['full'])}")
    out.mkdir(parents=True, exist_ok=True)
    report: dict[str, Any] = {"budget": args.budget, "threads": args.threads, "published": PUBLISHED, "runs": []}
    if args.diagnose_twin:
        report["twin_diagnosis"] = diagnose_twin(args.diagnose_twin, args.seed)
        (out / "learning.json").write_text(json.dumps(report, indent=1))
    for agent, env in runs:
        report["runs"].append(_run_one(agent, env, BUDGETS[args.budget][env], out, args.threads, args.seed))
        (out / "learning.json").write_text(json.dumps(report, indent=1))  # partial results survive a kill
    if report["runs"]:
        report["plot"] = str(plot(report["runs"], out / "learning.png"))
    (out / "learning.json").write_text(json.dumps(report, indent=1))
    summary = {k: v for k, v in report.items() if k != "runs"}
    summary["runs"] = [{"agent": r["agent"], "env": r["env"], "wall_s": round(r["wall_s"], 1),
                        "curve": [(e["step"], round(e["mean"], 2)) for e in r["evaluations"]],
                        "train_episode_returns": r["train_episode_returns"]} for r in report["runs"]]
    if "twin_diagnosis" in summary:
        summary["twin_diagnosis"]["random_policy"].pop("min_distance_mm_per_episode", None)
    print(json.dumps(summary, indent=1))


if __name__ == "__main__":
    main()
