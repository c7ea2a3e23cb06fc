"""``sslrl status`` and the operator's ``sslrl estop / resume / pump / home``: the ROS side of the command line
(``sslrl up``, which can add the app's dry run and view to a stack, is ``sslrl.up_cli``)."""

from __future__ import annotations

import argparse


def add_link_arguments(parser: argparse.ArgumentParser) -> None:
    """``--robot-host`` and ``--network``: reach a robot host over the link, as ``sslrl up --robot-host`` does."""
    from ros_nodes.launcher import NETWORK_PROFILES

    parser.add_argument("--robot-host", metavar="HOST",
                        help="on the learner host: reach the robot host HOST over the link (its Fast DDS profile, "
                             "discovery on the subnet, HOST as static peer; --network lan unless given)")
    parser.add_argument("--network", choices=sorted(NETWORK_PROFILES),
                        help="the link's Fast DDS profile (config/ros/fastdds_NETWORK.xml), as `sslrl up --network`")


def link_environment(args: argparse.Namespace) -> dict[str, str] | None:
    """The link's environment for ``--robot-host`` / ``--network`` (``launcher.network_environment``), or None."""
    from ros_nodes.launcher import network_environment

    if not args.robot_host and not args.network:
        return None
    return network_environment(args.network or "lan", [args.robot_host] if args.robot_host else [])


def add_parsers(sub: argparse._SubParsersAction) -> None:
    timeout_help = "seconds to wait for the stack's services (discovery can take ~3 s)"
    estop = sub.add_parser("estop", help="EMERGENCY STOP: stop the arm, pump off, latch until `sslrl resume`",
                           description="Engage the driver's latched stop (/uarm/estop) and pause the learner. "
                                       "Exit 0 engaged, 1 refused, 3 no answer (cut the power).")
    estop.add_argument("--timeout", type=float, default=10.0, help=timeout_help)
    add_link_arguments(estop)
    estop.set_defaults(func=cmd_operator, action="estop")
    resume = sub.add_parser("resume", help="release the stop latch and resume the learner",
                            description="Release the driver's stop latch (/uarm/release) and resume the learner.")
    resume.add_argument("--timeout", type=float, default=10.0, help=timeout_help)
    add_link_arguments(resume)
    resume.set_defaults(func=cmd_operator, action="resume")
    pump = sub.add_parser("pump", help="switch the suction pump: sslrl pump off (on is refused while latched)")
    pump.add_argument("state", choices=["off", "on"])
    pump.add_argument("--timeout", type=float, default=10.0, help=timeout_help)
    add_link_arguments(pump)
    pump.set_defaults(func=cmd_operator, action="pump")
    home = sub.add_parser("home", help="move the arm to the start pose of config/ros/safety.yaml",
                          description="Send the start pose (safety geometry `home`) as a goal and wait for it.")
    home.add_argument("--timeout", type=float, default=10.0, help=timeout_help)
    home.add_argument("--move-timeout", type=float, default=30.0, help="seconds the move may take")
    home.add_argument("--safety-file", help="safety file over config/ros/safety.yaml (default: the site file)")
    add_link_arguments(home)
    home.set_defaults(func=cmd_operator, action="home")

    status = sub.add_parser("status", help="show running nodes, topics and their rates (rclpy graph API)")
    status.add_argument("--seconds", type=float, default=2.0, help="how long to measure topic rates")
    add_link_arguments(status)
    status.set_defaults(func=cmd_status)


def cmd_operator(args: argparse.Namespace) -> int:
    from ros_nodes.operator import run

    if not args.timeout > 0:
        raise ValueError(f"--timeout must be > 0 seconds, got {args.timeout}")
    kwargs = {}
    if args.action == "pump":
        kwargs["on"] = args.state == "on"
    if args.action == "home":
        kwargs.update(move_timeout_s=args.move_timeout, safety_file=args.safety_file)
    return run(args.action, args.timeout, network=link_environment(args), **kwargs)


def cmd_status(args: argparse.Namespace) -> int:
    from ros_nodes.status import print_status

    return print_status(args.seconds, network=link_environment(args))
