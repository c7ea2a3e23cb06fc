"""``sslrl`` subcommands. Each one is a thin adapter from arguments to a library call."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import sys
import time
from pathlib import Path

import yaml

from sslrl.setting_flags import add_setting_flags, given_settings
from sslrl_core.config import (
    AgentConfig,
    ConfigError,
    TrainConfig,
    available_agents,
    load_agent_config,
    parse_overrides,
    validate_agent_bounds,
)
from sslrl_core.run_config import RunOptions, agent_for_run, train_config_for


def _add_train(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("train", help="train an agent preset on an environment",
                       description="Train pixel SAC (+ augmentation + SSL losses) and evaluate it. The run settings "
                                   "are declared once (sslrl_core.config.TrainConfig, sslrl_core.run_config."
                                   "RunOptions); the learner node takes the same ones as ROS parameters.")
    add_setting_flags(p, RunOptions)
    add_setting_flags(p, TrainConfig)
    p.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    p.add_argument("--env-arg", action="append", default=[], metavar="KEY=VALUE",
                   help="extra env option, e.g. --env-arg time_limit=2 (DMControl episode length in seconds)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override an agent field, e.g. --set encoder.tanh=true --set hidden_dim=256")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_train, interrupt_hint="continue with the same command and --resume")


def cmd_train(args: argparse.Namespace) -> int:
    from sslrl.envs import env_factory
    from sslrl_core.workspace import Workspace

    run_given = given_settings(args, RunOptions)
    options = RunOptions(**run_given)
    given = {**given_settings(args, TrainConfig), "env_kwargs": parse_overrides(args.env_arg)}
    agent_fields = parse_overrides(args.set)
    saved = saved_config(Path(options.out)) if args.resume else None
    notes: list[str] = []
    if saved is not None:  # --resume: the run's config.yaml, with what was given on top
        train_cfg, agent_cfg = resumed_config(saved, given, run_given, agent_fields)
    else:
        preset = load_agent(options.agent, agent_fields)  # the file's and --set's problems, one line each
        train_cfg = train_config_for(given, preset)
        agent_cfg, notes = agent_for_run(options, train_cfg.image_size, agent_fields)
    validate_agent_bounds(agent_cfg)
    for note in notes:
        print(f"note: {note}", file=sys.stderr)
    if train_cfg.init_encoder and not os.path.isfile(train_cfg.init_encoder):
        raise FileNotFoundError(f"--init-encoder {train_cfg.init_encoder}: no such file")
    check_env_args(train_cfg)
    out = Path(options.out)
    existed = out.exists()
    try:
        workspace = Workspace(train_cfg, agent_cfg, env_factory(train_cfg), out, resume=args.resume,
                              progress=not args.quiet, graceful_stop=True, async_updates=options.mode == "async",
                              max_updates_per_step=options.max_updates_per_step)
    except BaseException:
        if not existed:  # refused while setting up (a bad encoder file, no such env): leave no empty run behind
            remove_if_only_lock(out)
        raise
    if options.record_bag:
        from sslrl.recording.cli import recorder_for_workspace

        workspace.observers.append(recorder_for_workspace(workspace, options.record_bag, options.record_split_mb))
    t0 = time.monotonic()
    result = workspace.train()
    print(json.dumps({"out": options.out, **result}))
    print(human_summary(out, result, workspace.eval_history, time.monotonic() - t0), file=sys.stderr)
    return 0


def human_summary(out: Path, result: dict, evals: list[dict], wall_s: float) -> str:
    """What a person wants at the end of a run, beside the JSON line: time, steps, the evaluations, where
    everything is, and how to look at the curves."""
    from sslrl_core.checkpoint import latest_checkpoint
    from sslrl_core.workspace import format_duration

    lines = [f"done in {format_duration(wall_s)}: {result['env_steps']} env steps, {result['episodes']} episodes"
             + (f", {result['faults']} fault(s) ridden through" if result.get("faults") else "")]
    if evals:
        final, best = evals[-1], max(evals, key=lambda e: e["mean_return"])
        lines.append(f"evaluation: final {final['mean_return']:.2f} (+- {final['std_return']:.2f} over "
                     f"{len(final['returns'])} episodes at step {final['step']}), best {best['mean_return']:.2f} "
                     f"at step {best['step']}")
    lines.append(f"logs: {out / 'train.jsonl'}, {out / 'eval.jsonl'}; checkpoint: {latest_checkpoint(out)}")
    lines.append(f"TensorBoard: {out / 'tb'} (open with: tensorboard --logdir {out / 'tb'})")
    return "\n".join(lines)


AGENT_OPTIONS = ("agent", "batch_size", "hidden_dim", "crop_size", "crop_magnitude")
"""The run options that change the agent configuration."""


def saved_config(out: Path) -> dict | None:
    """A run directory's config.yaml (``train`` and ``agent`` sections), or None where it has none."""
    from sslrl_core.run import CONFIG

    path = out / CONFIG
    if not path.is_file():
        return None
    try:
        doc = yaml.safe_load(path.read_text())
    except (yaml.YAMLError, UnicodeDecodeError):
        raise ConfigError(f"{path}: not a readable run configuration (YAML)") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("train"), dict) or not isinstance(doc.get("agent"), dict):
        raise ConfigError(f"{path}: not a run configuration (no train and agent sections)")
    return doc


def resumed_config(saved: dict, given: dict, run_given: dict, agent_fields: dict) -> tuple[TrainConfig, AgentConfig]:
    """The configuration a ``--resume`` continues: the saved one, with the options given on top (a changed
    architecture or env is then refused by name when the checkpoint loads)."""
    from sslrl_core.config import deep_merge, from_dict, saved_train_fields

    train = saved_train_fields(saved["train"])
    train.update({k: v for k, v in given.items() if k != "env_kwargs"})
    if given.get("env_kwargs"):
        train["env_kwargs"] = given["env_kwargs"]
    train_cfg = from_dict(TrainConfig, train, "train")
    if "agent" in run_given:  # another preset: built as a fresh run builds it (the checkpoint names what differs)
        agent_cfg, _ = agent_for_run(RunOptions(**run_given), train_cfg.image_size, agent_fields)
        return train_cfg, agent_cfg
    fields = dict(agent_fields)
    for name in ("batch_size", "hidden_dim"):
        if name in run_given:
            fields[name] = run_given[name]
    for view in ("rl_aug", "ssl_aug"):
        crop = {k: run_given[o] for k, o in (("out_size", "crop_size"), ("magnitude", "crop_magnitude"))
                if o in run_given}
        if crop:
            fields[view] = {**fields.get(view, {}), **crop}
    return train_cfg, from_dict(AgentConfig, deep_merge(saved["agent"], fields), "agent")


def remove_if_only_lock(out: Path) -> None:
    """Remove run directory ``out`` if it holds nothing but the training lock."""
    lock = out / ".train.lock"
    if out.is_dir() and {p.name for p in out.iterdir()} <= {lock.name}:
        lock.unlink(missing_ok=True)
        out.rmdir()


def load_agent(spec: str, overrides: dict) -> AgentConfig:
    """``--agent`` (a preset or a YAML file) with ``--set`` overrides, every problem a one-line ConfigError."""
    path = Path(spec)
    if path.suffix in (".yaml", ".yml"):
        if not path.is_file():
            raise FileNotFoundError(f"--agent {spec}: no such file")
        try:
            data = yaml.safe_load(path.read_text())
        except UnicodeDecodeError:
            raise ConfigError(f"--agent {spec}: not a text file") from None
        except yaml.YAMLError as exc:
            mark = getattr(exc, "problem_mark", None)
            where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
            problem = getattr(exc, "problem", None) or "syntax error"
            raise ConfigError(f"--agent {spec}: not valid YAML ({problem}{where})") from None
        if data is not None and not isinstance(data, dict):
            raise ConfigError(f"--agent {spec}: expected a mapping of agent fields, got a {type(data).__name__}")
    cfg = load_agent_config(spec, overrides)
    validate_agent_bounds(cfg)
    return cfg


def check_env_args(cfg: TrainConfig) -> None:
    """An ``--env-arg`` the env family's make_env does not take is a one-line error before anything starts."""
    import inspect

    from sslrl.envs import family_factory, split_env_name

    make = family_factory(split_env_name(cfg.env)[0])
    params = inspect.signature(make).parameters
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    known = [n for n, p in params.items() if p.kind is not inspect.Parameter.VAR_POSITIONAL and n != "task"]
    taken = {"seed", "fast_render", "image_size", "frame_stack", "action_repeat"}
    for key in cfg.env_kwargs:
        if key not in params or key in taken:
            options = ", ".join(n for n in known if n not in taken) or "none"
            raise ConfigError(f"--env-arg {key}: not an option of {cfg.env.split(':')[0]} environments "
                              f"(known: {options})")


def _add_agents(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("agents", help="list the agent presets")
    p.set_defaults(func=cmd_agents)


def cmd_agents(args: argparse.Namespace) -> int:
    for name in available_agents():
        cfg = load_agent_config(name)
        losses = ", ".join(f"{loss.name}={loss.weight:g}" for loss in cfg.ssl) or "no SSL"
        print(f"{name:28s} {cfg.description or ''} [{losses}]")
    return 0


def _add_calibrate(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("calibrate", help="fit the camera maps (with --twin: against the MuJoCo twin, no ROS); "
                                         "`calibrate board` / `calibrate intrinsics`: the lens",
                       description="Calibrate the cameras from AprilTag detections; further options go to the "
                                   "routine (see `sslrl calibrate --twin --help`). `sslrl calibrate board --out "
                                   "board.png` writes the ChArUco board, `sslrl calibrate intrinsics --camera top` "
                                   "fits a camera's lens from it.", add_help=False)
    p.add_argument("--twin", action="store_true", help="run against the MuJoCo twin without ROS")
    p.set_defaults(func=cmd_calibrate, passthrough=True, help_text=p.format_help)


def _wants_help(args: argparse.Namespace) -> bool:
    """``--help`` of a passthrough command that has no routine to hand it to (its own help is printed)."""
    return any(a in ("-h", "--help") for a in args.extra)


def cmd_calibrate(args: argparse.Namespace) -> int:
    if not (args.extra and args.extra[0] in ("board", "intrinsics")) and not args.twin and _wants_help(args):
        print(args.help_text(), end="")
        return 0
    if args.extra and args.extra[0] in ("board", "intrinsics"):
        from calibration.intrinsics_cli import board_main, intrinsics_main

        rest = args.extra[1:] + (["--twin"] if args.twin else [])
        if args.extra[0] == "board":
            return board_main(rest)
        if "--twin" not in rest:
            return intrinsics_main(rest)  # a real camera: no MuJoCo loaded
        from sim_twin.calibration_twin import calibration_twin

        return intrinsics_main(rest, calibration_twin)
    if not args.twin:
        raise ValueError("on the robot the calibration runs as the calibration node's service "
                         "(`sslrl up robot`, then call /calibration/run); use --twin to calibrate the twin here")
    from calibration.cli import calibrate_twin_main
    from sim_twin.calibration_twin import calibration_twin

    return calibrate_twin_main(args.extra, calibration_twin)


def _add_target(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("target", help="`target tune`: propose the cube's HSV thresholds from a snapshot",
                       description="`sslrl target tune --image SNAPSHOT.png --box X,Y,WIDTH,HEIGHT` proposes the "
                                   "cube's HSV thresholds from a snapshot (see `sslrl target tune --help`).",
                       add_help=False)
    p.set_defaults(func=cmd_target, passthrough=True, help_text=p.format_help)


def cmd_target(args: argparse.Namespace) -> int:
    if (not args.extra or args.extra[0] != "tune") and _wants_help(args):
        print(args.help_text(), end="")
        return 0
    if not args.extra or args.extra[0] != "tune":
        raise ValueError("usage: sslrl target tune --image SNAPSHOT.png --box X,Y,WIDTH,HEIGHT")
    from calibration.tune import tune_main

    return tune_main(args.extra[1:])


def _add_twin_serial(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("twin-serial", help="serve the uArm serial protocol from the twin on a pseudo-terminal",
                       add_help=False)
    p.set_defaults(func=cmd_twin_serial, passthrough=True)


def cmd_twin_serial(args: argparse.Namespace) -> int:
    from sim_twin.serial_emulator import main as emulator_main

    return emulator_main(args.extra)


SUBCOMMAND_MODULES = (
    "sslrl.up_cli",  # up
    "ros_nodes.cli",  # estop, resume, pump, home, status
    "sslrl.recording.cli",  # bag, pretrain
    "sslrl.analysis_cli",  # analysis
    "sslrl.experiments.cli",  # bench, report, search
    "sslrl.bringup.cli",  # doctor, snapshot, video
    "sslrl.view.cli",  # view, jog
)


def build_parser() -> argparse.ArgumentParser:
    from sslrl.errors import OneLineParser

    parser = OneLineParser(prog="sslrl", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    _add_train(sub)
    _add_agents(sub)
    _add_calibrate(sub)
    _add_target(sub)
    _add_twin_serial(sub)
    for module in SUBCOMMAND_MODULES:  # each registers its own subcommands
        importlib.import_module(module).add_parsers(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, "passthrough", False):
        from sslrl.errors import EXIT_EXPECTED

        print(f"sslrl {args.command}: error: unrecognized arguments: {' '.join(extra)} (see sslrl {args.command} "
              "--help)", file=sys.stderr)
        return EXIT_EXPECTED
    args.extra = extra
    if getattr(args, "passthrough", False):
        from sslrl.errors import one_line_argparse_errors

        with one_line_argparse_errors():
            return run_command(args)
    return run_command(args)


def run_command(args: argparse.Namespace) -> int:
    """Run a parsed subcommand under the error policy (``sslrl.errors``): expected failures are one line and
    exit 2, bugs keep their traceback; Ctrl-C, SIGTERM and SIGHUP take one path (``sslrl_core.stop``: a training
    checkpoints at the end of its episode) and exit 128 + the signal's number (130, 143, 129) with the command's
    hint."""
    import signal
    import threading

    from sslrl.errors import EXIT_EXPECTED, expected_message
    from sslrl_core.stop import clear_stop_request, interrupt_on_signals, restore_handlers, stop_signal

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = {signum: signal.getsignal(signum) for signum in (signal.SIGTERM, signal.SIGHUP)}
        interrupt_on_signals()
    try:
        return args.func(args)
    except KeyboardInterrupt as exc:
        signum = stop_signal(exc)
        hint = getattr(args, "interrupt_hint", "")
        how = "interrupted" if signum == signal.SIGINT else f"stopped by {signal.Signals(signum).name}"
        print(f"sslrl {args.command}: {how}{'; ' + hint if hint else ''}", file=sys.stderr)
        return 128 + signum
    except Exception as exc:
        message = expected_message(exc)
        if message is None:
            raise
        print(f"sslrl {args.command}: error: {message}", file=sys.stderr)
        return EXIT_EXPECTED
    finally:
        clear_stop_request()
        if previous is not None:
            restore_handlers(previous)
