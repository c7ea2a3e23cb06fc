"""``sslrl view`` and ``sslrl jog``: watching and steering a running stack."""

from __future__ import annotations

import argparse
import json

from uarm.motion_limits import MAX_STEP_M


def add_parsers(sub: argparse._SubParsersAction) -> None:
    view = sub.add_parser("view", help="serve the running stack to the Foxglove app (WebSocket, localhost)",
                          description="A Foxglove WebSocket server bridging the running stack: camera, debug and "
                                      "mask images (JPEG), the 3-D scene in uarm_base, plots, health and the "
                                      "operator's services. Open it in Foxglove with the layout in "
                                      "config/foxglove/sslrl.json.")
    view.add_argument("--port", type=int, default=8765, help="WebSocket port (default 8765; 0: any free port)")
    view.add_argument("--host", default="127.0.0.1",
                      help="address to bind (default 127.0.0.1); beyond loopback the view is read-only unless "
                           "--control and --token are both given")
    view.add_argument("--token", help="the control token (default: $SSLRL_VIEW_TOKEN, else a fresh one printed at "
                                      "start); the operator's services need ws://HOST:PORT/?token=TOKEN")
    view.add_argument("--control", action="store_true",
                      help="bound beyond loopback, serve the operator's services to connections with --token")
    view.add_argument("--allow-origin", action="append", default=[], metavar="ORIGIN",
                      help="also accept browser connections from ORIGIN (e.g. http://localhost:8080); the Foxglove "
                           "app's https://app.foxglove.dev is accepted, native clients (no Origin) always are")
    view.add_argument("--image-rate", type=float, default=5.0, help="most JPEG frames per second per image stream")
    view.add_argument("--jpeg-quality", type=int, default=80, help="JPEG quality 1..100")
    view.add_argument("--camera-stream", choices=["small", "raw", "compressed"], default="small",
                      help="camera views from the learner's small frames (default; what a recording holds), the "
                           "native 640x480 frames (more CPU and bandwidth), or the robot side's JPEG of them "
                           "(/<camera>/image_raw/compressed, passed on: for a view on the learner host, so that no "
                           "raw frame crosses the link)")
    view.add_argument("--compressed", dest="camera_stream", action="store_const", const="compressed",
                      help="the same as --camera-stream compressed")
    view.add_argument("--max-step-m", type=float, default=MAX_STEP_M.default,
                      help="the learner's max_step_m (to draw actions)")
    view.set_defaults(func=cmd_view)

    jog = sub.add_parser("jog", help="step the arm by millimetres (sslrl jog z -5), or touch off the table",
                         description="`sslrl jog AXIS MM` moves the tool tip MM millimetres along x, y or z of "
                                     "uarm_base through the running driver and prints the reached pose; targets "
                                     "outside the driver's workspace are refused. `sslrl jog touch-off` lowers the "
                                     "tip until the suction-cup switch fires and stores the table height in the "
                                     "site safety file.")
    jog.add_argument("axis", choices=["x", "y", "z", "touch-off"], help="axis to jog, or touch-off")
    jog.add_argument("mm", nargs="?", type=float, help="millimetres (signed) for x, y, z")
    jog.add_argument("--step-mm", type=float, default=1.0, help="touch-off: descent step (default 1 mm)")
    jog.add_argument("--max-travel-mm", type=float, default=60.0, help="touch-off: give up after this descent")
    jog.add_argument("--safety-file", help="touch-off: site safety file to write (default: uarm.safety's site file)")
    jog.add_argument("--timeout", type=float, default=20.0, help="seconds to wait for the driver's answers")
    jog.set_defaults(func=cmd_jog)


def cmd_view(args: argparse.Namespace) -> int:
    import os

    from ros_nodes.launcher import stack_environment
    from sslrl.view.node import main

    if not 0 <= args.port <= 65535:
        raise ValueError(f"--port must be 0..65535, got {args.port}")
    from sslrl.view.gate import FOXGLOVE_ORIGINS
    from sslrl.view.node import TOKEN_ENV

    os.environ.update({k: v for k, v in stack_environment().items() if k.startswith(("ROS_", "FASTRTPS"))})
    if args.token is not None:
        if not args.token.strip():
            raise ValueError("--token must not be empty")
        os.environ[TOKEN_ENV] = args.token
    origins = ",".join(json.dumps(o) for o in (*FOXGLOVE_ORIGINS, *args.allow_origin))
    main(["sslrl-view", "--ros-args", "-p", f"port:={args.port}", "-p", f"host:={args.host}",
          "-p", f"control:={'true' if args.control else 'false'}", "-p", f"allowed_origins:=[{origins}]",
          "-p", f"image_rate_hz:={float(args.image_rate)}", "-p", f"jpeg_quality:={args.jpeg_quality}",
          "-p", f"max_step_m:={float(args.max_step_m)}", "-p", f"camera_stream:={args.camera_stream}"])
    return 0


def cmd_jog(args: argparse.Namespace) -> int:
    from sslrl.bringup.jog import ArmLink, find_table, jog, store_table_height

    if args.axis == "touch-off" and args.mm is not None:
        raise ValueError("touch-off takes no distance")
    if args.axis != "touch-off" and args.mm is None:
        raise ValueError(f"jog {args.axis} needs a distance in mm, e.g. sslrl jog {args.axis} -5")
    link = ArmLink(timeout_s=args.timeout)
    try:
        if args.axis == "touch-off":
            table = find_table(link, args.step_mm, args.max_travel_mm)
            print(f"touch-off: the suction-cup switch fired at z {table * 1000:.2f} mm", flush=True)
            path, geometry = store_table_height(table, args.safety_file)
            print(f"touch-off: table_z_m {table:.5f} stored in {path}; restart the stack to apply it", flush=True)
            return 0
        reached = jog(link, args.axis, args.mm)
        print(f"pose: x {reached[0] * 1000:.1f} y {reached[1] * 1000:.1f} z {reached[2] * 1000:.1f} mm", flush=True)
        return 0
    finally:
        link.close()

