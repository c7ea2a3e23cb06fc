"""Does the remote-local split learn as a local run does? One pixel SAC run with the actor and the learner apart:
the actor acts from the weights the learner last sent (every ``--policy-period-s``, float16), its transitions
cross a link that loses and duplicates items, and the learner stores each once and updates. The env, the agent
and the budget are those of the README's pixel-easy figure (``sslrl train`` on ``twin:reacher_easy``), so the
curve can be set beside the local SAC-Aug(100) curve of ``docs/learning/pixel-easy``.

Both halves run in this process, in two threads, joined by ``sslrl_core.remote.memory_link.MemoryLink``: the
loops, the outbox, the inbox, the acknowledgements and the weights are the ones the two hosts run
(``ros_nodes.actor_node``, ``ros_nodes.remote_learner_node``); only the transport differs.

A learner host fast enough for the update ratio is emulated: a CPU here updates far slower than a robot steps,
and a remote-local actor never waits for updates, so unpaced the run would measure this CPU instead of the split.
Before each step the actor waits while the learner trails its allowed updates (``max_updates_per_step`` per
transition after the seed steps) by more than ``--lag`` updates. The weights' staleness is measured instead of
assumed: the env steps the actor played per policy it loaded.

Writes ``OUT/eval.jsonl``, ``train.jsonl`` and ``config.yaml`` as ``sslrl train`` does (``eval.jsonl`` also
records the policy version that played each evaluation), ``OUT/remote_learning.json`` (the curve beside the local
one of ``--compare``, the link's figures, the staleness, wall time; printed too, as one JSON line) and
``OUT/learning.png`` (both curves; ``--plot-only`` draws it again from the logs).

Measured (2026-12-24, 2-core machine with a CI run beside it half the time, one torch thread, seed 0, 5 % loss,
2 % duplicates; ``docs/learning/pixel-easy-remote-local``): 199.0 at 10k and 198.8 at 8k (local: 164.8 and 198.4);
10,000 transitions stored once from 10,744 items (684 sent again, 351 duplicates dropped, none lost for good);
15.6 env steps per policy loaded; 72 min wall.

Usage: python benchmarks/bench_remote_learning.py --out runs/remote-easy [--steps 10000] [--loss 0.05]
       [--dup 0.02] [--lag 20] [--policy-period-s 2] [--compare docs/learning/pixel-easy/sac-aug-100]
       [--agent sac-aug-100] [--env twin:reacher_easy] [--threads 1]
"""

from __future__ import annotations

import argparse
import json
import signal
import sys
import threading
import time
from pathlib import Path

import gymnasium as gym

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sslrl.envs import env_factory  # noqa: E402
from sslrl_core.config import load_agent_config  # noqa: E402
from sslrl_core.logger import read_jsonl  # noqa: E402
from sslrl_core.remote.actor import RemoteActor  # noqa: E402
from sslrl_core.remote.learner import RemoteLearner  # noqa: E402
from sslrl_core.remote.memory_link import MemoryLink  # noqa: E402
from sslrl_core.run_config import RunOptions, agent_for_run, train_config_for  # noqa: E402

LOCAL = ROOT / "docs" / "learning" / "pixel-easy" / "sac-aug-100"


class LearnerPaced(gym.Wrapper):
    """Each step waits while the learner trails its allowed updates by more than ``lag``: a learner host that keeps
    the update ratio, whatever this CPU manages. Evaluation steps never wait (no transition arrives during them,
    so the learner catches up)."""

    def __init__(self, env: gym.Env, learner: RemoteLearner, lag: int) -> None:
        super().__init__(env)
        self.learner, self.lag = learner, lag
        self.waited_s = 0.0

    def _behind(self) -> float:
        learner = self.learner
        if not learner.learning:
            return 0.0
        allowed = (learner.env_steps - learner.cfg.seed_steps + 1) * learner.max_updates_per_step
        return allowed - learner.updates

    def step(self, action):
        t0 = time.monotonic()
        while self._behind() > self.lag and not self.learner._closing.is_set():
            time.sleep(0.005)
        self.waited_s += time.monotonic() - t0
        return self.env.step(action)


def _shown(path: Path) -> str:
    """``path`` relative to the repository when it lies inside it (the JSON is committed)."""
    try:
        return str(path.resolve().relative_to(ROOT))
    except ValueError:
        return str(path)


def _local_curve(run: Path) -> dict[int, float]:
    path = run / "eval.jsonl"
    return {int(r["step"]): float(r["mean_return"]) for r in read_jsonl(path)} if path.is_file() else {}


def plot(out: Path, compare: Path) -> Path:
    """``out/learning.png``: the remote-local curve beside the local run's, mean and std of each evaluation."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.6))
    for run, label in ((compare, "local (sslrl train)"), (out, "remote-local (actor and learner apart)")):
        evals = read_jsonl(run / "eval.jsonl") if (run / "eval.jsonl").is_file() else []
        if not evals:
            continue
        steps = [int(e["step"]) for e in evals]
        mean = [float(e["mean_return"]) for e in evals]
        std = [float(e["std_return"]) for e in evals]
        (line,) = ax.plot(steps, mean, marker="o", label=label)
        ax.fill_between(steps, [m - d for m, d in zip(mean, std, strict=True)],
                        [m + d for m, d in zip(mean, std, strict=True)], alpha=0.2, color=line.get_color())
    ax.set_xlabel("env steps")
    ax.set_ylabel("evaluation return")
    ax.set_title("SAC-Aug(100) on twin:reacher_easy, from pixels")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / "learning.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--env", default="twin:reacher_easy")
    ap.add_argument("--agent", default="sac-aug-100")
    ap.add_argument("--steps", type=int, default=10_000)
    ap.add_argument("--seed-steps", type=int, default=1000)
    ap.add_argument("--batch-size", type=int, default=32)
    ap.add_argument("--eval-every", type=int, default=1000)
    ap.add_argument("--eval-episodes", type=int, default=5)
    ap.add_argument("--alpha-lr", type=float, default=1e-3, help="as the local pixel-easy runs (DrQ's)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--loss", type=float, default=0.05, help="share of items and acks the link loses")
    ap.add_argument("--dup", type=float, default=0.02, help="share of items the link delivers twice")
    ap.add_argument("--lag", type=int, default=20, help="updates the learner may trail before the actor waits")
    ap.add_argument("--policy-period-s", type=float, default=2.0)
    ap.add_argument("--compare", default=str(LOCAL), help="a local run's directory: its curve goes beside")
    ap.add_argument("--image-size", type=int, default=None, help="frame side (default: the preset's)")
    ap.add_argument("--plot-only", action="store_true", help="draw OUT/learning.png from the logs and exit")
    args = ap.parse_args()
    if args.plot_only:
        print(plot(Path(args.out), Path(args.compare)))
        return 0

    # The configuration `sslrl train` builds from the same options (cmd_train): the preset, then the run's settings.
    options = RunOptions(agent=args.agent, out=args.out, batch_size=args.batch_size)
    extra = {"alpha_lr": args.alpha_lr}
    given = {"env": args.env, "seed": args.seed, "steps": args.steps, "seed_steps": args.seed_steps,
             "eval_every": args.eval_every, "eval_episodes": args.eval_episodes, "fast_render": True,
             "num_threads": args.threads, "checkpoint_every": args.steps, "image_size": args.image_size}
    train_cfg = train_config_for({k: v for k, v in given.items() if v is not None},
                                 load_agent_config(args.agent, extra))
    agent_cfg, notes = agent_for_run(options, train_cfg.image_size, extra)
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    env = env_factory(train_cfg)(train_cfg.seed)
    link = MemoryLink(loss=args.loss, dup=args.dup, seed=args.seed)
    learner = RemoteLearner(train_cfg, agent_cfg, link, args.out, obs_space=env.observation_space,
                            action_space=env.action_space, policy_period_s=args.policy_period_s, progress=True)
    paced = LearnerPaced(env, learner, args.lag)
    actor = RemoteActor(paced, link, seed=train_cfg.seed, progress=False)
    result: dict = {}

    def act() -> None:
        try:
            result["actor"] = actor.run()
        except KeyboardInterrupt:  # a stop (Ctrl-C, SIGTERM) reached the actor too
            pass
        except BaseException as exc:  # noqa: BLE001 - reported, and the learner is told to stop below
            result["actor_error"] = f"{type(exc).__name__}: {exc}"
            signal.raise_signal(signal.SIGTERM)  # the learner checkpoints and stops, as on the robot host
        finally:
            env.close()  # in the thread that rendered: the GL context is current here

    thread = threading.Thread(target=act, name="actor", daemon=True)
    t0 = time.monotonic()
    cpu0 = time.process_time()
    thread.start()
    try:
        result["learner"] = learner.train()
    except KeyboardInterrupt:
        thread.join(timeout=60)
        print(f"stopped: {result.get('actor_error', 'interrupted')}", file=sys.stderr)
        return 1
    thread.join(timeout=60)
    wall_s, cpu_s = time.monotonic() - t0, time.process_time() - cpu0

    evals = read_jsonl(Path(args.out) / "eval.jsonl")
    local = _local_curve(Path(args.compare))
    curve = [{"step": int(r["step"]), "remote_local": round(float(r["mean_return"]), 2),
              "local": local.get(int(r["step"])), "policy_version": r.get("policy_version")} for r in evals]
    stats = actor.stats
    summary = {
        "env": args.env, "agent": args.agent, "steps": args.steps, "batch_size": args.batch_size,
        "link": {"loss": args.loss, "dup": args.dup, "items_sent": link.sent, "resent": actor.outbox.resent,
                 "duplicates_dropped": result["learner"]["duplicates"], "lost_for_good": result["learner"]["dropped"],
                 "item_mbytes": round(link.bytes_sent / 1e6, 1), "policy_mbytes": round(link.policy_bytes / 1e6, 1)},
        "updates": result["learner"]["updates"], "transitions_stored": learner.replay.transitions_written,
        "policy": {"period_s": args.policy_period_s, "loads": stats["policy_loads"],
                   "env_steps_per_policy": round(stats["steps"] / max(1, stats["policy_loads"]), 1)},
        "actor_waited_s": round(paced.waited_s, 1), "wall_s": round(wall_s, 1), "cpu_s": round(cpu_s, 1),
        "curve": curve, "compare": _shown(Path(args.compare)) if local else None,
        "final": curve[-1] if curve else None
    }
    (Path(args.out) / "remote_learning.json").write_text(json.dumps(summary, indent=1))
    plot(Path(args.out), Path(args.compare))
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
