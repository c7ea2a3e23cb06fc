"""``sslrl analysis ...``: the paper's representation analysis (appendix of "Empirical Analysis").

* ``dataset``: state-based SAC on cartpole swingup, five seeds; every transition of each run (its whole
  replay buffer: 100k env steps = 12,500 transitions at action repeat 8) is recorded with the rendered
  pixel observations and the system state (``/sslrl/state``), one bag per run: DIR/run_0 ... run_4.
* ``metrics``: Dynamic Awareness and Orthogonality on the full dataset, Diversity on one run, and the
  state-prediction MSE of a two-layer MLP trained on the first runs and tested on the last, for a
  checkpoint's critic encoder; one JSON record per checkpoint, with its evaluation score.
* ``correlate``: Pearson r between scores and each metric across checkpoints (the paper's table).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

STATE_KEY, STATE_TOPIC = "state", "/sslrl/state"


# --- the dataset -----------------------------------------------------------------------------------------
def make_state_pixel_env(task: str, seed: int, image_size: int, fast_render: bool, time_limit: float | None):
    """The pixel env of the benchmarked agents (same render, repeat, stack), with the state in ``info``."""
    from sim_twin.dmc import ActionRepeat, CheckedAction, DMCPixels, FrameStack, dmc_settings

    class DMCPixelsWithState(DMCPixels):
        def _state(self) -> np.ndarray:
            observation = self._env.task.get_observation(self._env.physics)
            return np.concatenate([np.asarray(v, np.float64).ravel() for v in observation.values()]).astype(
                np.float32)

        def observe(self):
            frame, info = super().observe()
            return frame, {**info, STATE_KEY: self._state()}

    settings = dmc_settings()

    def per_task(table: dict) -> Any:
        return table.get(task, table["default"])

    domain, name = task.split("-", 1)
    env = DMCPixelsWithState(domain, name, seed=seed, image_size=image_size,
                             camera_id=per_task(settings["camera_id"]), fast_render=fast_render,
                             time_limit=time_limit)
    env = CheckedAction(FrameStack(ActionRepeat(env, per_task(settings["action_repeat"])), settings["frame_stack"]))
    env.action_space.seed(seed)
    return env


def collect_run(bag: Path, task: str, seed: int, env_steps: int, *, image_size: int = 100, seed_steps: int = 1000,
                fast_render: bool = False, time_limit: float | None = None, sac_overrides: dict | None = None,
                progress: bool = True) -> int:
    """One state-SAC run, every transition recorded; returns the number of transitions."""
    import torch

    from sslrl.recording.recorder import BagRecorder
    from sslrl_core.state_sac import StateReplay, StateSACAgent, StateSACConfig

    torch.manual_seed(seed)
    env = make_state_pixel_env(task, seed, image_size, fast_render, time_limit)
    repeat = int(env.get_wrapper_attr("action_repeat"))
    action_dim = int(env.action_space.shape[0])
    agent_steps = max(1, env_steps // repeat)
    obs, info = env.reset(seed=seed)
    state_dim = info[STATE_KEY].size
    agent = StateSACAgent(state_dim, action_dim, StateSACConfig(**(sac_overrides or {})), seed=seed)
    replay = StateReplay(agent_steps, state_dim, action_dim)
    rng = np.random.default_rng(seed)
    recorder = BagRecorder(bag, env.observation_space.shape, int(env.get_wrapper_attr("frame_stack")), action_dim,
                           extra_topics={STATE_KEY: STATE_TOPIC}, env=f"dmc:{task}",
                           info={"policy": "state-sac", "seed": seed, "action_repeat": repeat})
    try:
        recorder.on_reset(obs, info)
        for step in tqdm(range(agent_steps), desc=f"state SAC {task} s{seed}", unit="step", disable=not progress):
            state = info[STATE_KEY]
            if step < seed_steps:
                action = rng.uniform(-1, 1, action_dim).astype(np.float32)
            else:
                action = agent.act(state)
                agent.update(replay, rng)
            obs, reward, terminated, truncated, info = env.step(action)
            replay.add_transition(state, action, reward, info[STATE_KEY], terminated)
            recorder.on_step(action, reward, obs, terminated, truncated, info)
            if (terminated or truncated) and step + 1 < agent_steps:
                obs, info = env.reset()
                recorder.on_reset(obs, info)
    finally:
        recorder.close()
        env.close()
    return agent_steps


def cmd_dataset(args: argparse.Namespace) -> int:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    overrides = {"batch_size": args.batch_size, "hidden_dim": args.hidden_dim}
    for run in range(args.runs):
        bag = out / f"run_{run}"
        if (bag / "metadata.yaml").exists():
            print(f"{bag}: already collected, skipped", file=sys.stderr)
            continue
        if bag.exists():
            raise FileExistsError(f"{bag} is an interrupted collection; delete it to collect run {run} again")
        collect_run(bag, args.task, args.seed + run, args.steps, image_size=args.image_size, seed_steps=args.seed_steps,
                    fast_render=args.fast_render, time_limit=args.time_limit, sac_overrides=overrides,
                    progress=not args.quiet)
    print(json.dumps({"dataset": str(out), "runs": [str(out / f"run_{r}") for r in range(args.runs)]}))
    return 0


# --- metrics of a checkpoint -----------------------------------------------------------------------------
def dataset_runs(dataset: str | Path) -> list[Path]:
    runs = sorted(Path(dataset).glob("run_*"), key=lambda p: int(p.name.split("_")[1]))
    if not runs:
        raise FileNotFoundError(f"{dataset} holds no run_<i> bags; build it with `sslrl analysis dataset`")
    return runs


def load_checkpoint_agent(path: str | Path, obs_shape: tuple[int, ...], frame_stack: int, action_dim: int):
    """(agent, score, env steps) of a run directory or checkpoint file; the score is its latest evaluation. The
    agent reads the dataset's observations (its shape and frame stack), whatever env the run trained on."""
    import gymnasium as gym

    from sslrl_core.run import load_run

    run = load_run(path)
    obs_space = gym.spaces.Box(0, 255, tuple(obs_shape), np.uint8)
    action_space = gym.spaces.Box(-1.0, 1.0, (action_dim,), np.float32)
    agent = run.make_agent("cpu", seed=0, observation_space=obs_space, action_space=action_space,
                           frame_stack=frame_stack)
    return agent, run.score, run.env_steps


def run_features(agent, bag: Path, batch: int = 256, seed: int = 0) -> dict[str, Any]:
    """phi, phi', V and the state of every transition of one run."""
    import torch

    from sslrl.recording.reader import load_bag
    from sslrl_core.analysis import encode, state_values

    loaded = load_bag(bag)
    n = len(loaded.buffer)
    phi, phi_next, values = [], [], []
    for start in range(0, n, batch):
        b = loaded.buffer.gather(np.arange(start, min(start + batch, n)))
        z = encode(agent, b.obs)
        phi.append(z)
        phi_next.append(encode(agent, b.next_obs))
        values.append(state_values(agent, b.obs, z, seed=seed + start))
    return {"phi": torch.cat(phi), "phi_next": torch.cat(phi_next), "values": torch.cat(values),
            "state": torch.from_numpy(loaded.values(STATE_KEY, "obs")), "meta": loaded.meta}


def checkpoint_metrics(checkpoint: str | Path, dataset: str | Path, *, diversity_run: int = 0, seed: int = 0,
                       epochs: int = 50, progress: bool = True) -> dict[str, Any]:
    import torch

    from sslrl.recording.reader import open_bag
    from sslrl_core.analysis import diversity, dynamic_awareness, orthogonality, state_prediction_mse

    runs = dataset_runs(dataset)
    if len(runs) < 2:
        raise ValueError("the state-prediction MSE needs at least two runs (train on the first, test on the last)")
    meta = open_bag(runs[0]).meta
    agent, score, env_steps = load_checkpoint_agent(checkpoint, meta.obs_shape, meta.frame_stack, meta.action_dim)
    features = [run_features(agent, run, seed=seed) for run in tqdm(runs, desc="encode runs", disable=not progress)]
    phi = torch.cat([f["phi"] for f in features])
    phi_next = torch.cat([f["phi_next"] for f in features])
    generator = torch.Generator().manual_seed(seed)
    return {
        "checkpoint": str(checkpoint), "dataset": str(dataset), "step": env_steps, "score": score,
        "samples": int(phi.shape[0]),
        "dynamic_awareness": dynamic_awareness(phi, phi_next, generator=generator),
        "orthogonality": orthogonality(phi),
        "diversity": diversity(features[diversity_run]["phi"], features[diversity_run]["values"]),
        "prediction_mse": state_prediction_mse(
            torch.cat([f["phi"] for f in features[:-1]]), torch.cat([f["state"] for f in features[:-1]]),
            features[-1]["phi"], features[-1]["state"], epochs=epochs, seed=seed),
    }


def cmd_metrics(args: argparse.Namespace) -> int:
    out = open(args.out, "a") if args.out else None
    try:
        for checkpoint in args.checkpoint:
            record = checkpoint_metrics(checkpoint, args.dataset, diversity_run=args.diversity_run, seed=args.seed,
                                        epochs=args.epochs, progress=not args.quiet)
            line = json.dumps(record)
            print(line)
            if out is not None:
                out.write(line + "\n")
                out.flush()
    finally:
        if out is not None:
            out.close()
    return 0


def cmd_correlate(args: argparse.Namespace) -> int:
    from sslrl_core.analysis import METRICS, correlation_table

    records = []
    for path in args.results:
        with open(path) as fh:
            records += [json.loads(line) for line in fh if line.strip()]
    if len(records) < 2:
        raise ValueError(f"need metric records of at least two checkpoints, got {len(records)}")
    table = correlation_table(records)
    print("  ".join(f"{m:>18}" for m in METRICS if m in table))
    print("  ".join(f"{table[m]:>18.3f}" for m in METRICS if m in table))
    print(json.dumps({"checkpoints": len(records), "pearson": table}))
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    analysis = sub.add_parser("analysis", help="representation analysis: dataset, metrics, correlations",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    verbs = analysis.add_subparsers(dest="analysis_command", required=True)
    p = verbs.add_parser("dataset", help="state-based SAC runs recorded with pixels and states (one bag per run)")
    p.add_argument("--out", required=True, help="dataset directory (run_0 ... run_<runs-1>)")
    p.add_argument("--task", default="cartpole-swingup")
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--steps", type=int, default=100_000, help="environment steps per run")
    p.add_argument("--seed", type=int, default=0, help="seed of the first run; run i uses seed + i")
    p.add_argument("--seed-steps", type=int, default=1000, help="agent steps of random actions before updates")
    p.add_argument("--image-size", type=int, default=100, help="render size (the pixel agents' 100)")
    p.add_argument("--batch-size", type=int, default=1024)
    p.add_argument("--hidden-dim", type=int, default=1024)
    p.add_argument("--time-limit", type=float, help="episode length in seconds (default: the task's)")
    p.add_argument("--fast-render", action="store_true")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_dataset)
    p = verbs.add_parser("metrics", help="the four metrics of checkpoints on a dataset (JSON lines)")
    p.add_argument("--checkpoint", action="append", required=True, help="run directory or checkpoint.pt (repeat)")
    p.add_argument("--dataset", required=True, help="directory written by `sslrl analysis dataset`")
    p.add_argument("--out", help="append the records to this JSON-lines file")
    p.add_argument("--diversity-run", type=int, default=0, help="run the Diversity is computed on")
    p.add_argument("--epochs", type=int, default=50, help="epochs of the state-prediction MLP")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=cmd_metrics)
    p = verbs.add_parser("correlate", help="Pearson r between scores and metrics across checkpoints")
    p.add_argument("results", nargs="+", help="JSON-lines files of `sslrl analysis metrics`")
    p.set_defaults(func=cmd_correlate)
