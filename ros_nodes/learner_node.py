"""The learner: any preset of the learning library on the reacher over topics, in its own (torch) process.

Its ROS parameters (``--ros-args -p name:=value`` or the launcher's YAML) are generated from the run settings'
one declaration: ``sslrl_core.run_config.RunOptions`` (agent, out, batch_size, hidden_dim, crop_size,
crop_magnitude, record_bag, record_split_mb, mode, max_updates_per_step), ``sslrl_core.config.TrainConfig``
(steps, seed, seed_steps, replay_capacity, image_size, eval_every, eval_episodes, checkpoint_every, log_every,
device, num_threads, save_buffer, init_encoder, fault_retries, fault_backoff_s) and
``ros_nodes.ros_env.ReacherEnvConfig`` (episode_steps, max_step_m, step_timeout_s, reset_timeout_s,
reset_reply_s, reset_wait_s, step_period_s, late_step_margin, clock_probe_s, allow_clock_offset): the same names,
types, SI units, bounds and help as ``sslrl train``'s flags. A setting whose CLI default is "unset" (the preset's)
is 0 or "" here. A run directory that holds a checkpoint is resumed.

Render, seed steps and crops come from the preset (``elo-sac-v3`` renders 116 and crops 88 / 89 -> 84) unless the
parameters set them; a crop window larger than an explicitly smaller render (a smoke run at 48 px) is clamped to
the frame, and the learner says so.
"""

from __future__ import annotations

import json
import signal
import sys
from pathlib import Path

if __name__ == "__main__":  # stopped while importing torch (a stack that stops at once): nothing to save, no traceback
    for _signum in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(_signum, lambda signum, frame: sys.exit(128 + signum))

from ros_nodes.node_main import exit_with_parent
from ros_nodes.params import declare_settings, refuse_unknown
from ros_nodes.ros_env import ReacherEnvConfig, RosReacherEnv, close_node, open_node
from sslrl_core.config import TrainConfig, load_agent_config
from sslrl_core.run_config import RunOptions, agent_for_run, train_config_for
from sslrl_core.stop import interrupt_on_signals, stop_signal
from sslrl_core.workspace import CHECKPOINT, Workspace

TWIN_RENDER = 100
"""The camera frame side when neither the preset nor the parameters set one (the twin's and robot's default)."""

ROBOT_TRAIN = {"env": "ros:reacher", "frame_stack": 1, "action_repeat": 1}
"""What the robot fixes: one frame per camera per observation, one move per action."""


def read_parameters(node, *extra: type) -> tuple:
    """(run options, the train settings given, the env's config without its image size, then one instance of each
    ``extra`` settings class), from the node's parameters; any bad or unknown one is a one-line ValueError."""
    run_values, _ = declare_settings(node, RunOptions)
    train_values, train_given = declare_settings(node, TrainConfig)
    env_values, _ = declare_settings(node, ReacherEnvConfig)
    extras = tuple(cls(**declare_settings(node, cls)[0]) for cls in extra)
    refuse_unknown(node)
    options = RunOptions(**run_values)
    # The robot's defaults (e.g. checkpoint_every 1000) are parameters' defaults; the preset's seed steps and render
    # size apply unless those two were given.
    given = {k: v for k, v in train_values.items() if k not in ("seed_steps", "image_size") or k in train_given}
    if options.crop_size and given.get("image_size") and options.crop_size > given["image_size"]:
        raise ValueError(f"learner: crop_size {options.crop_size} exceeds image_size {given['image_size']}")
    return (options, given, ReacherEnvConfig(**env_values), *extras)


def run_configs(node, options: RunOptions, given: dict) -> tuple[TrainConfig, object]:
    """(train config, agent config) of the run the parameters describe (the preset's render size and crops unless
    given; notes on clamped crops are logged)."""
    preset = load_agent_config(options.agent)
    train_cfg = train_config_for({**given, **ROBOT_TRAIN}, preset, fallback_image_size=TWIN_RENDER)
    agent_cfg, notes = agent_for_run(options, train_cfg.image_size)
    for note in notes:
        node.get_logger().warning(note)
    return train_cfg, agent_cfg


def run(args: list[str] | None = None) -> dict:
    context, node = open_node("learner", args)
    env = None
    try:
        options, given, env_cfg = read_parameters(node)
        train_cfg, agent_cfg = run_configs(node, options, given)
        env = RosReacherEnv(env_cfg, node=node, image_size=train_cfg.image_size)
        offset = env.measure_clock_offset()  # a robot on another host: its clock against ours, or a refusal
        if offset is not None:
            print(f"learner: {offset.describe()}", flush=True)
        env.check_step_deadline()  # the step cycle against the driver's watchdog: one warning line if it does not fit
        out = Path(options.out)
        resume = (out / CHECKPOINT).exists()
        if resume:
            node.get_logger().info(f"resuming the run in {out}")
        # SIGTERM, SIGHUP or Ctrl-C (the launcher stopping the stack): the episode in flight is cut after its step,
        # the run checkpoints and the learner exits (sslrl_core.stop).
        workspace = Workspace(train_cfg, agent_cfg, lambda seed: env, out, resume=resume, progress="lines",
                              async_updates=options.mode == "async",
                              max_updates_per_step=options.max_updates_per_step, graceful_stop=True,
                              stop_cuts_episode=True)
        workspace.status_hooks.append(env.status.hook)
        env.status.add_values(lambda: {"env_step": workspace.env_steps})  # live at each 1 Hz republish
        if options.record_bag:
            from sslrl.recording.cli import recorder_for_workspace

            bag = Path(options.record_bag)
            if resume and bag.exists():  # bags are never overwritten: the resumed part is a bag of its own
                bag = bag.with_name(f"{bag.name}.from-{workspace.env_steps}")
            workspace.observers.append(recorder_for_workspace(workspace, bag, options.record_split_mb))
        result = workspace.train()
        result["env_stats"] = env.summary()  # counts, late steps, step p50 / p95, the achieved control period
        result["status_changes"] = [state for state, _ in env.status.history]
        return result
    finally:
        close_node(context, node, env)


def torch_node_main(run, args: list[str] | None, errors: tuple[type[BaseException], ...]) -> None:
    """The ``main`` of a node that learns or acts in its own torch process (the learner, remote-local's actor and
    remote learner): a stop signal before training ends it at once and quietly, a dead parent ends it too
    (checkpointing on the way out), ``errors`` (bad input, a robot that kept failing: the run is checkpointed)
    are one line and exit 2, and the run's summary is the last line of its output."""
    interrupt_on_signals()
    exit_with_parent()
    try:
        result = run(args if args is not None else sys.argv)
    except KeyboardInterrupt as exc:  # the loop printed where the run stopped and how it resumes
        sys.exit(128 + stop_signal(exc))
    except errors as exc:
        print(f"error: {exc}", file=sys.stderr, flush=True)
        sys.exit(2)
    print(json.dumps(result), flush=True)


def main(args: list[str] | None = None) -> None:
    from sslrl_core.errors import FaultLimitError

    torch_node_main(run, args, (ValueError, FileExistsError, FileNotFoundError, FaultLimitError))


if __name__ == "__main__":
    main()
