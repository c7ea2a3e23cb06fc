"""``sslrl up``, ``sslrl status`` and the operator's ``sslrl estop / resume / pump / home``: the ROS side of the
command line."""

from __future__ import annotations

import argparse
import sys

from sslrl_core.config import parse_overrides


def add_parsers(sub: argparse._SubParsersAction) -> None:
    up = sub.add_parser("up", help="start a ROS 2 stack (twin or robot), each node in its own process",
                        description="Start every node of config/ros/STACK.yaml; Ctrl-C stops them all.")
    from ros_nodes.launcher import known_stacks

    up.add_argument("stack", help=f"{', '.join(known_stacks())} (config/ros/), or a stack YAML file")
    up.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                    help="override a node parameter, e.g. --set learner.steps=2000 --set twin.real_time=false")
    up.add_argument("--only", help="comma-separated nodes to start (e.g. twin,target for a viewer session)")
    up.add_argument("--calibrate", action="store_true",
                    help="run the calibration service before the learner starts")
    up.add_argument("--log-dir", help="where node logs go (default: a new temporary folder)")
    up.add_argument("--quiet", action="store_true", help="do not echo node output")
    up.add_argument("--view", action="store_true", help="also start the Foxglove view (`sslrl view`) in the stack")
    up.add_argument("--view-port", type=int, default=8765, help="WebSocket port of --view (default 8765)")
    up.add_argument("--dry-run", action="store_true",
                    help="arm read-only: the driver refuses every move and pump-on, no reset node; the learner's "
                         "actions are drawn in the view but never reach the arm (stacks with a driver node)")
    up.set_defaults(func=cmd_up)

    timeout_help = "seconds to wait for the stack's services (discovery can take ~3 s)"
    estop = sub.add_parser("estop", help="EMERGENCY STOP: stop the arm, pump off, latch until `sslrl resume`",
                           description="Engage the driver's latched stop (/uarm/estop) and pause the learner. "
                                       "Exit 0 engaged, 1 refused, 3 no answer (cut the power).")
    estop.add_argument("--timeout", type=float, default=10.0, help=timeout_help)
    estop.set_defaults(func=cmd_operator, action="estop")
    resume = sub.add_parser("resume", help="release the stop latch and resume the learner",
                            description="Release the driver's stop latch (/uarm/release) and resume the learner.")
    resume.add_argument("--timeout", type=float, default=10.0, help=timeout_help)
    resume.set_defaults(func=cmd_operator, action="resume")
    pump = sub.add_parser("pump", help="switch the suction pump: sslrl pump off (on is refused while latched)")
    pump.add_argument("state", choices=["off", "on"])
    pump.add_argument("--timeout", type=float, default=10.0, help=timeout_help)
    pump.set_defaults(func=cmd_operator, action="pump")
    home = sub.add_parser("home", help="move the arm to the start pose of config/ros/safety.yaml",
                          description="Send the start pose (safety geometry `home`) as a goal and wait for it.")
    home.add_argument("--timeout", type=float, default=10.0, help=timeout_help)
    home.add_argument("--move-timeout", type=float, default=30.0, help="seconds the move may take")
    home.add_argument("--safety-file", help="safety file over config/ros/safety.yaml (default: the site file)")
    home.set_defaults(func=cmd_operator, action="home")

    status = sub.add_parser("status", help="show running nodes, topics and their rates (rclpy graph API)")
    status.add_argument("--seconds", type=float, default=2.0, help="how long to measure topic rates")
    status.set_defaults(func=cmd_status)


def cmd_up(args: argparse.Namespace) -> int:
    from ros_nodes.launcher import Stack, call_trigger, load_stack

    overrides = parse_overrides(args.set)
    for node, values in overrides.items():
        if not isinstance(values, dict):
            raise ValueError(f"--set {node}=... must name NODE.PARAM=VALUE")
    specs = load_stack(args.stack, overrides, args.only.split(",") if args.only else None)
    if args.dry_run or args.view:
        from sslrl.view.stack import adapt_stack

        specs = adapt_stack(specs, dry_run=args.dry_run, view_port=args.view_port if args.view else None)
    stack = Stack(specs, args.log_dir, echo=not args.quiet)
    print(f"sslrl up: {len(specs)} nodes ({', '.join(s.name for s in specs)}); logs in {stack.log_dir}",
          file=sys.stderr)

    def calibrate() -> None:
        if not args.calibrate:
            return
        ok, message = call_trigger("/calibration/run", timeout_s=900.0)
        print(f"sslrl up: calibration {'done' if ok else 'FAILED'}: {message}", file=sys.stderr)
        if not ok:
            raise RuntimeError(f"calibration failed: {message}")

    try:
        return stack.run(before_main=calibrate)
    except RuntimeError as exc:
        print(f"sslrl up: {exc}", file=sys.stderr)
        return 1


def cmd_operator(args: argparse.Namespace) -> int:
    from ros_nodes.operator import run

    if not args.timeout > 0:
        raise ValueError(f"--timeout must be > 0 seconds, got {args.timeout}")
    kwargs = {}
    if args.action == "pump":
        kwargs["on"] = args.state == "on"
    if args.action == "home":
        kwargs.update(move_timeout_s=args.move_timeout, safety_file=args.safety_file)
    return run(args.action, args.timeout, **kwargs)


def cmd_status(args: argparse.Namespace) -> int:
    from ros_nodes.status import print_status

    return print_status(args.seconds)
