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
    from ros_nodes.launcher import NETWORK_PROFILES, ROLES, SPLITS

    up.add_argument("--role", choices=ROLES,
                    help="two hosts: robot runs the hardware side (every node but the learner, the only /estop and "
                         "/resume), learner the learner alone (default: all; learner with --robot-host or a "
                         "learner-only stack)")
    up.add_argument("--robot-host", metavar="HOST", help="the robot host's address, for the learner side (implies "
                                                         "--role learner and --network lan unless given)")
    up.add_argument("--learner-host", metavar="HOST", help="the learner host's address, for the robot side (optional: "
                                                           "the learner's probes find the robot host)")
    up.add_argument("--network", choices=sorted(NETWORK_PROFILES),
                    help="Fast DDS profile of the link between the hosts (config/ros/fastdds_NETWORK.xml; default "
                         "lan for --role robot|learner, the loopback-only profile otherwise)")
    up.add_argument("--allow-clock-offset", action="store_true",
                    help="--role learner: start even when the robot host's clock is over 50 ms off (the offset is "
                         "still measured and applied)")
    up.add_argument("--split", choices=SPLITS, default="remote-only",
                    help="how the learning is split between the hosts, the same on both: remote-only (default), the "
                         "learner on the learner host acts and updates; remote-local, an actor on the robot host acts "
                         "from a copy of the policy and the learner host updates and sends the weights back")
    up.set_defaults(func=cmd_up)


def up_role(args: argparse.Namespace, specs) -> str:
    """The side of a split stack this launcher runs (``--role``, else learner with --robot-host or a stack of
    the learner alone, else all); refuses the combinations that cannot work, in one line."""
    role = args.role or ("learner" if args.robot_host or all(s.main for s in specs) else "all")
    if args.robot_host and role != "learner":
        raise ValueError(f"--robot-host is the learner side's option, not --role {role}'s")
    if args.learner_host and role != "robot":
        raise ValueError(f"--learner-host is the robot side's option (--role robot), not --role {role}'s")
    if getattr(args, "dry_run", False) and getattr(args, "split", "remote-only") != "remote-only":
        raise ValueError("--dry-run runs the learner node of remote-only; leave out --split remote-local")
    if role == "learner" and args.calibrate:
        raise ValueError("--calibrate runs on the robot side (sslrl up STACK --role robot --calibrate)")
    if args.allow_clock_offset and role != "learner":
        raise ValueError("--allow-clock-offset is the learner side's option (--role learner)")
    return role


def cmd_up(args: argparse.Namespace) -> int:
    from ros_nodes.launcher import (
        LEARNER_CLOCK_PROBE_S,
        Stack,
        call_trigger,
        load_stack,
        network_environment,
        split_specs,
    )

    overrides = parse_overrides(args.set)
    for node, values in overrides.items():
        if not isinstance(values, dict):
            raise ValueError(f"--set {node}=... must name NODE.PARAM=VALUE")
    specs = load_stack(args.stack, overrides, args.only.split(",") if args.only else None)
    role = up_role(args, specs)
    specs = split_specs(specs, role, args.split)
    network = None
    if args.network or role != "all":
        peers = [h for h in (args.robot_host, args.learner_host) if h]
        network = network_environment(args.network or "lan", peers)
    if role == "learner" and args.split == "remote-only":
        for spec in specs:  # the learner measures the robot host's clock before its first step
            spec.parameters.setdefault("clock_probe_s", LEARNER_CLOCK_PROBE_S)
            if args.allow_clock_offset:
                spec.parameters["allow_clock_offset"] = True
    if args.dry_run or args.view:
        from sslrl.view.stack import adapt_stack

        specs = adapt_stack(specs, dry_run=args.dry_run, view_port=args.view_port if args.view else None)
    stack = Stack(specs, args.log_dir, echo=not args.quiet, estop=role != "learner", network=network)
    where = f"; role {role}" + (f", network {args.network or 'lan'}" if network else "")
    if args.split != "remote-only":
        where += f", split {args.split}"
    if network and "ROS_STATIC_PEERS" in network:
        where += f", peers {network['ROS_STATIC_PEERS']}"
    print(f"sslrl up: {len(specs)} nodes ({', '.join(s.name for s in specs)}){where}; logs in {stack.log_dir}",
          file=sys.stderr)

    def calibrate() -> None:
        if not args.calibrate:
            return
        ok, message = call_trigger("/calibration/run", timeout_s=900.0, network=network)
        print(f"sslrl up: calibration {'done' if ok else 'FAILED'}: {message}", file=sys.stderr)
        if not ok:
            raise RuntimeError(f"calibration failed: {message}")

    try:
        return stack.run(before_main=calibrate)
    except RuntimeError as exc:
        print(f"sslrl up: {exc}", file=sys.stderr)
        return 1
