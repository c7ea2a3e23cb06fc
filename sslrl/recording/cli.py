"""``sslrl bag ...`` commands and the recorder that ``sslrl train --record-bag`` attaches to a run."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any


def recorder_for_workspace(workspace: Any, path: str | Path, split_size_mb: float = 0.0) -> Any:
    """A ``BagRecorder`` shaped like the workspace's env, with the run's provenance in its self-description."""
    from sslrl.recording.recorder import BagRecorder

    cfg = workspace.cfg
    info = {"agent": workspace.agent_cfg.name, "seed": cfg.seed, "action_repeat": workspace.action_repeat,
            "image_size": cfg.image_size, "out": str(workspace.out_dir)}
    return BagRecorder(path, workspace.obs_shape, workspace.frame_stack, int(workspace.env.action_space.shape[0]),
                       split_size_mb=split_size_mb, env=cfg.env, info=info)


def cmd_bag_info(args: argparse.Namespace) -> int:
    from sslrl.recording.info import format_summary, summarize

    summary = summarize(args.path)
    print(json.dumps(summary.to_dict()) if args.json else format_summary(summary))
    return 0


def cmd_bag_recover(args: argparse.Namespace) -> int:
    from sslrl.recording.info import summarize
    from sslrl.recording.recover import recover_bag

    recover_bag(args.path, args.out, args.split_mb)
    summary = summarize(args.out)  # counted as `sslrl bag info` counts them
    complete = len(summary.returns)
    print(f"recovered {summary.transitions} transitions in {len(summary.episodes)} episodes ({complete} complete) "
          f"of {args.path} into {args.out}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    bag = sub.add_parser("bag", help="inspect and repair transition recordings (rosbag2 MCAP)",
                         description="Transition recordings written by `sslrl train --record-bag` or the ROS learner.")
    verbs = bag.add_subparsers(dest="bag_command", required=True)
    p = verbs.add_parser("info", help="topics, counts, duration, episodes and returns of a recording")
    p.add_argument("path", help="bag directory (or one .mcap file)")
    p.add_argument("--json", action="store_true", help="one JSON object instead of text")
    p.set_defaults(func=cmd_bag_info)
    p = verbs.add_parser("recover", help="rewrite a killed recording into a closed bag (for ros2 bag info/play)")
    p.add_argument("path", help="bag directory left by a killed recording (no metadata.yaml)")
    p.add_argument("out", help="new bag directory")
    p.add_argument("--split-mb", type=float, default=0.0, help="split the new bag into files of this size")
    p.set_defaults(func=cmd_bag_recover)

    from sslrl.recording.pretrain_cli import add_parser as add_pretrain

    add_pretrain(sub)
