"""``sslrl doctor``, ``sslrl snapshot``, ``sslrl video``: the bring-up side of the command line."""

from __future__ import annotations

import argparse
from pathlib import Path

from sslrl.bringup.doctor import ROOT


def add_parsers(sub: argparse._SubParsersAction) -> None:
    doctor = sub.add_parser("doctor", help="check the arm, cameras, calibration, ROS setup and GPU; print fixes",
                            description="One pass/fail line per check, with the fix when it fails. Exit code 1 "
                                        "when a required check fails.")
    mode = doctor.add_mutually_exclusive_group()
    mode.add_argument("--robot", action="store_true", help="check the real arm and USB cameras (the default)")
    mode.add_argument("--twin", action="store_true",
                      help="run the checks against the twin (serial emulator in this process, twin renders)")
    mode.add_argument("--udev-rules", action="store_true",
                      help="print udev rules giving the arm and cameras stable names (/dev/uarm, /dev/cam_top, ...)")
    mode.add_argument("--network", choices=("lan", "wifi"),
                      help="check a host of a split stack: the link's Fast DDS profile (config/ros/fastdds_NETWORK."
                           "xml) loads, the kernel allows its socket buffers, and with --peer the robot host answers")
    doctor.add_argument("--peer", metavar="HOST",
                        help="--network on the learner host: the robot host, probed (clock offset) over the link")
    doctor.add_argument("--peer-seconds", type=float, default=10.0, help="--network --peer: how long to wait")
    doctor.add_argument("--port", help="the arm's serial port (default: found by its USB id, else /dev/ttyACM0)")
    doctor.add_argument("--cameras", default="0,1",
                        help="top,front cameras: indices, /dev paths or video files (default 0,1)")
    doctor.add_argument("--calibration-dir", default=str(ROOT / "config" / "calibration"),
                        help="where <prefix>_<camera>.yaml calibrations live")
    doctor.add_argument("--camera-seconds", type=float, default=1.0, help="how long to measure each camera's fps")
    doctor.add_argument("--drift", action="store_true",
                        help="robot: move the arm to the start pose and check that the tag appears where each "
                             "calibration projects it (the twin checks always do)")
    doctor.add_argument("--latency", action="store_true",
                        help="measure each camera's latency instead: the arm strokes the tool tag back and forth "
                             "while the cameras watch; prints latency_s per camera with its uncertainty (--twin: "
                             "the realistic twin, against its true latency)")
    doctor.add_argument("--latency-at", default=None, metavar="X,Y,Z",
                        help="--latency: centre of the strokes in mm, where every camera sees the tag "
                             "(default 265,-90,45)")
    doctor.add_argument("--tag-id", type=int, default=0, help="--latency on the robot: the tool tag's id")
    doctor.add_argument("--seed", type=int, default=0, help="--latency --twin: the realistic twin's seed")
    doctor.set_defaults(func=cmd_doctor)

    snapshot = sub.add_parser("snapshot", help="write the running stack's camera and debug images as PNG files",
                              description="Subscribe to /top/image_raw, /front/image_raw, /target/debug_image and "
                                          "/calibration/debug_image for a few seconds; write the newest frame of "
                                          "each as DIR/<topic>.png.")
    snapshot.add_argument("--out", required=True, help="folder for the PNG files")
    snapshot.add_argument("--seconds", type=float, default=3.0, help="how long to wait for frames")
    snapshot.set_defaults(func=cmd_snapshot)

    video = sub.add_parser("video", help="render evaluation episodes (--checkpoint) or recorded ones (--bag) to MP4",
                           description="Both camera views side by side, upscaled, with episode, step, reward and "
                                       "return; one frame per episode start and per step.")
    source = video.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", help="a run directory (sslrl train --out) or its checkpoint.pt")
    source.add_argument("--bag", help="a recording (sslrl train --record-bag)")
    video.add_argument("--env", help="FAMILY:TASK for --checkpoint (default: the run's own env)")
    video.add_argument("--env-arg", action="append", default=[], metavar="KEY=VALUE",
                       help="env option for --checkpoint, e.g. --env-arg episode_steps=50")
    video.add_argument("--episodes", type=int, help="episodes to render (default: 3 for --checkpoint, all of a bag)")
    video.add_argument("--seed", type=int, default=0, help="seed of the first evaluation episode")
    video.add_argument("--scale", type=int, default=3, help="upscaling of each camera view")
    video.add_argument("--fps", type=int, default=10, help="frames per second of the video")
    video.add_argument("--device", default="cpu", help="torch device of the agent")
    video.add_argument("--out", required=True, help="the MP4 file to write")
    video.set_defaults(func=cmd_video)


def cmd_doctor(args: argparse.Namespace) -> int:
    from sslrl.bringup import doctor

    if args.udev_rules:
        print(doctor.udev_rules(), end="")
        return 0
    if args.network:
        from sslrl.bringup.network import network_checks

        return doctor.report(network_checks(args.network, args.peer, args.peer_seconds))
    if args.peer:
        raise ValueError("--peer goes with --network lan|wifi")
    calibration_dir = Path(args.calibration_dir)
    if args.latency:
        return _doctor_latency(args)
    if args.twin:
        results = doctor.twin_checks(calibration_dir, args.camera_seconds)
    else:
        cameras = [c.strip() for c in args.cameras.split(",") if c.strip()]
        results = doctor.robot_checks(args.port, cameras, calibration_dir, args.camera_seconds, drift=args.drift)
    return doctor.report(results)


def _doctor_latency(args: argparse.Namespace) -> int:
    from sslrl.bringup import doctor, latency

    centre = latency.CENTRE_MM
    if args.latency_at is not None:
        try:
            centre = tuple(float(v) for v in args.latency_at.split(","))
        except ValueError:
            centre = ()
        if len(centre) != 3:
            raise ValueError(f"--latency-at must be X,Y,Z in mm, got {args.latency_at!r}")
    if args.twin:
        results, estimates = latency.twin_latency_checks(args.seed, centre)
    else:
        cameras = [c.strip() for c in args.cameras.split(",") if c.strip()]
        results, estimates = latency.robot_latency_checks(args.port or doctor.default_port(), cameras, args.tag_id,
                                                          centre)
    code = doctor.report(results)
    for line in latency.paste_lines(estimates, twin=args.twin):
        print(line, flush=True)
    return code if estimates else 1


def cmd_snapshot(args: argparse.Namespace) -> int:
    from sslrl.bringup.snapshot import take_snapshot

    written = take_snapshot(args.out, args.seconds)
    for topic, path in written.items():
        print(f"{topic}: {path}" if path else f"{topic}: no frame in {args.seconds:g} s (is its node running?)")
    if not any(written.values()):
        print("snapshot: no images at all: start the stack (sslrl up twin|robot) first")
        return 1
    return 0


def cmd_video(args: argparse.Namespace) -> int:
    from sslrl.bringup import video
    from sslrl_core.config import parse_overrides

    if args.scale < 1 or (args.episodes is not None and args.episodes < 1):
        raise ValueError("--scale and --episodes must be >= 1")
    if args.bag:
        if args.env or args.env_arg:
            raise ValueError("--env and --env-arg apply to --checkpoint; a bag's episodes are rendered as recorded")
        frames = video.bag_frames(args.bag, args.scale, args.episodes)
    else:
        frames = video.agent_frames(args.checkpoint, args.env, args.episodes or 3, args.scale, args.seed,
                                    parse_overrides(args.env_arg), args.device)
    count = video.write_video(frames, args.out, args.fps)
    print(f"video: {count} frames written to {args.out}")
    return 0
