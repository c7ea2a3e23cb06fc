"""The learner: any preset of the learning library on the reacher over topics, in its own (torch) process.

Parameters (``--ros-args -p name:=value`` or the launcher's YAML): agent, out, steps, seed, seed_steps,
batch_size, eval_every, eval_episodes, checkpoint_every, image_size, crop_size, crop_magnitude, max_step_m,
step_period_s, late_step_margin, reset_timeout_s, reset_wait_s, fault_retries, fault_backoff_s,
mode (sync: one update per step, as the paper; async: updates in another process, see
``async_updates``), max_updates_per_step, device. A run directory that holds a checkpoint is resumed.

Render and crop come from the preset (``elo-sac-v3`` renders 116 and crops 88 / 89 -> 84); image_size, crop_size
and crop_magnitude override them only when set (non-zero). A crop window larger than an explicitly smaller render
(a smoke run at 48 px) is clamped to the frame, and the learner says so.
"""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path

from ros_nodes.node_main import exit_with_parent
from ros_nodes.params import declare_all, refuse_unknown
from ros_nodes.ros_env import RosReacherEnv
from sslrl_core.config import AgentConfig, TrainConfig, load_agent_config
from sslrl_core.workspace import CHECKPOINT, Workspace

PARAMETERS = {
    "agent": ("sac-aug-100", "preset name or YAML path"),
    "out": ("runs/robot", "run directory (resumed when it holds a checkpoint)"),
    "steps": (100_000, "environment steps"),
    "seed": (0, "seed"),
    "seed_steps": (1000, "random-action steps before learning"),
    "batch_size": (512, "batch size"),
    "hidden_dim": (1024, "MLP width (smaller for smoke runs)"),
    "eval_every": (10_000, "env steps between evaluations (0: only at the end)"),
    "eval_episodes": (10, "episodes per evaluation"),
    "checkpoint_every": (1000, "env steps between checkpoints (at episode ends)"),
    "image_size": (0, "side of the small camera frames (0: the preset's render_size, else 100)"),
    "crop_size": (0, "encoder input side after augmentation (0: the preset's)"),
    "crop_magnitude": (0, "centre window of the random crop, both views (0: the preset's, e.g. 88 / 89)"),
    "episode_steps": (200, "steps per episode"),
    "max_step_m": (0.015, "largest relative move per axis"),
    "step_timeout_s": (5.0, "how long one step may wait for its messages"),
    "reset_timeout_s": (120.0, "how long one reset may take before it counts as a fault"),
    "reset_wait_s": (20.0, "how long a reset waits for the reset service to appear before it counts as a fault"),
    "fault_retries": (5, "faults in a row (failed reset, timeout, link, power) ridden through before the run stops"),
    "fault_backoff_s": (2.0, "wait after a fault, doubled for each further fault in a row (at most 60 s)"),
    "step_period_s": (0.0, "control period: moves are sent on this cycle (0: as soon as the step is ready)"),
    "late_step_margin": (0.25, "a step is late when its period exceeds step_period_s by this fraction "
                               "(step_period_s 0: when it takes over half of step_timeout_s)"),
    "mode": ("sync", "sync: one update per step; async: updates in another process"),
    "max_updates_per_step": (1.0, "async: bound on updates per env step"),
    "device": ("auto", "auto, cpu or cuda"),
    "threads": (1, "torch CPU threads"),
    "record_bag": ("", "record every transition to this rosbag2 MCAP bag (a new path; empty: no recording); a "
                       "resumed run records into PATH.from-<env step>"),
    "record_split_mb": (0.0, "split the recording into files of this size on disk (0: one file)"),
}


def read_parameters(node) -> dict:
    values = declare_all(node, PARAMETERS)
    refuse_unknown(node)
    if values["mode"] not in ("sync", "async"):
        raise ValueError(f"learner: mode must be sync or async, got {values['mode']!r}")
    for name in ("steps", "batch_size", "episode_steps"):
        if values[name] < 1:
            raise ValueError(f"learner: {name} must be >= 1, got {values[name]}")
    for name in ("step_timeout_s", "reset_timeout_s", "reset_wait_s"):
        if not values[name] > 0:
            raise ValueError(f"learner: {name} must be > 0 s, got {values[name]}")
    if not values["late_step_margin"] >= 0:
        raise ValueError(f"learner: late_step_margin must be >= 0, got {values['late_step_margin']}")
    for name in ("image_size", "crop_size", "crop_magnitude"):
        if values[name] < 0:
            raise ValueError(f"learner: {name} must be >= 0 (0: the preset's), got {values[name]}")
    if values["image_size"] and values["crop_size"] > values["image_size"]:
        raise ValueError(f"learner: crop_size {values['crop_size']} exceeds image_size {values['image_size']}")
    return values


TWIN_RENDER = 100
"""The camera frame side when neither the preset nor the parameters set one (the twin's and robot's default)."""


def learner_agent_config(p: dict) -> tuple[AgentConfig, int, list[str]]:
    """The preset with the node's explicit overrides: (agent config, frame side, notes for the log).

    Crop and render settings stay the preset's unless a parameter is set (non-zero)."""
    preset = load_agent_config(p["agent"], {"batch_size": p["batch_size"], "hidden_dim": p["hidden_dim"]})
    image_size = p["image_size"] or preset.render_size or TWIN_RENDER
    overrides: dict = {"batch_size": p["batch_size"], "hidden_dim": p["hidden_dim"]}
    notes = []
    for name in ("rl_aug", "ssl_aug"):
        view = getattr(preset, name)
        view_override: dict = {}
        if p["crop_size"]:
            view_override["out_size"] = p["crop_size"]
        if p["crop_magnitude"]:
            view_override["magnitude"] = p["crop_magnitude"]
        elif view.kind in ("crop", "translate") and view.magnitude is not None and view.magnitude > image_size:
            view_override["magnitude"] = image_size
            notes.append(f"{name}: the preset's crop window {view.magnitude} exceeds the {image_size} px frames; "
                         f"clamped to {image_size}")
        if view_override:
            overrides[name] = view_override
    return load_agent_config(p["agent"], overrides), image_size, notes


def run(args: list[str] | None = None) -> dict:
    env = RosReacherEnv(node_name="learner", args=args)
    try:
        p = read_parameters(env.node)
        agent_cfg, image_size, notes = learner_agent_config(p)
        for note in notes:
            env.node.get_logger().warning(note)
        p["image_size"] = image_size
        env.image_size = p["image_size"]
        env.max_step_m = p["max_step_m"]
        env.episode_steps = p["episode_steps"]
        env.step_timeout_s = p["step_timeout_s"]
        env.reset_timeout_s = p["reset_timeout_s"]
        env.reset_wait_s = p["reset_wait_s"]
        env.step_period_s = p["step_period_s"]
        env.timing.margin = p["late_step_margin"]
        env.observation_space = type(env.observation_space)(0, 255, (6, p["image_size"], p["image_size"]),
                                                            env.observation_space.dtype)
        train_cfg = TrainConfig(env="ros:reacher", seed=p["seed"], steps=p["steps"], seed_steps=p["seed_steps"],
                                image_size=p["image_size"], frame_stack=1, action_repeat=1,
                                eval_every=p["eval_every"], eval_episodes=p["eval_episodes"],
                                checkpoint_every=p["checkpoint_every"], device=p["device"], num_threads=p["threads"],
                                fault_retries=p["fault_retries"], fault_backoff_s=p["fault_backoff_s"])
        out = Path(p["out"])
        resume = (out / CHECKPOINT).exists()
        if resume:
            env.node.get_logger().info(f"resuming the run in {out}")
        workspace = Workspace(train_cfg, agent_cfg, lambda seed: env, out, resume=resume, progress="lines",
                              async_updates=p["mode"] == "async", max_updates_per_step=p["max_updates_per_step"])
        workspace.status_hooks.append(env.status.hook)
        if p["record_bag"]:
            from sslrl.recording.cli import recorder_for_workspace

            bag = Path(p["record_bag"])
            if resume and bag.exists():  # bags are never overwritten: the resumed part is a bag of its own
                bag = bag.with_name(f"{bag.name}.from-{workspace.env_steps}")
            workspace.observers.append(recorder_for_workspace(workspace, bag, p["record_split_mb"]))
        result = workspace.train()
        result["env_stats"] = env.summary()  # counts, late steps, step p50 / p95, the achieved control period
        result["status_changes"] = [state for state, _ in env.status.history]
        return result
    finally:
        env.close()


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def main(args: list[str] | None = None) -> None:
    from sslrl_core.errors import FaultLimitError

    signal.signal(signal.SIGTERM, _raise_interrupt)
    signal.signal(signal.SIGHUP, _raise_interrupt)
    exit_with_parent()  # a dead `sslrl up` (or terminal) ends the learner too, checkpointing on the way out
    try:
        result = run(args if args is not None else sys.argv)
    except KeyboardInterrupt:
        return
    except (ValueError, FileExistsError, FileNotFoundError, FaultLimitError) as exc:  # bad input, a robot that
        # kept failing (the run is checkpointed: `sslrl up` again resumes it)
        print(f"error: {exc}", file=sys.stderr, flush=True)
        sys.exit(2)
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
