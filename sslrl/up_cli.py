"""``sslrl up``: start a ROS 2 stack, each node in its own process, optionally with the app's dry run (the arm
read-only) and its Foxglove view; the launcher itself is ``ros_nodes.launcher``."""

from __future__ import annotations

import argparse
import sys

from sslrl_core.config import parse_overrides


def add_parsers(sub: argparse._SubParsersAction) -> None:
    from ros_nodes.launcher import known_stacks

    up = sub.add_parser("up", help="start a ROS 2 stack (twin or robot), each node in its own process",
                        description="Start every node of config/ros/STACK.yaml; Ctrl-C stops them all.")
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
