"""A subscriber for ``bench_split.py``, run inside one host's network namespace: it records every frame of the
topics it is given (header stamp, receipt time on the shared kernel clock, bytes); with --status it prints each
/learner/status as a JSON line, with --moves it records when each /uarm/move arrives. When a line ``window T0_NS
T1_NS`` arrives on stdin it waits until T1 plus --drain seconds and prints ``{"result": ...}``: per topic, the
frames stamped inside the window and the number of publishers the graph shows for it (and the moves that arrived
inside it). Each topic is subscribed with the QoS of ros_nodes.contract, as the learner and the view subscribe.

Usage: python benchmarks/split_probe.py --name NAME [--topics /top/image_small,...] [--status] [--moves] [--drain 2]
"""

from __future__ import annotations

import argparse
import json
import sys
import threading
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.signals import SignalHandlerOptions  # noqa: E402
from sensor_msgs.msg import CompressedImage, Image  # noqa: E402

from ros_nodes import contract  # noqa: E402


def _topic(name: str) -> tuple[type, object]:
    """The type and subscriber QoS the contract gives a topic (as the learner and the view subscribe); a topic it
    does not list: CompressedImage for .../compressed, else Image, with the sensor-data QoS."""
    for topic in contract.TOPICS:
        if topic.name == name:
            return topic.type, topic.qos_sub
    return (CompressedImage if name.endswith("/compressed") else Image), contract.SENSOR_QOS


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--name", required=True, help="the probe node's name")
    parser.add_argument("--topics", default="", help="comma-separated image topics (…/compressed: CompressedImage)")
    parser.add_argument("--status", action="store_true", help="print every /learner/status as a JSON line")
    parser.add_argument("--moves", action="store_true", help="record when each /uarm/move arrives (the learner's "
                                                                 "actions: its control period)")
    parser.add_argument("--drain", type=float, default=2.0, help="seconds after the window for frames in flight")
    args = parser.parse_args(argv)
    topics = [t for t in args.topics.split(",") if t]

    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node(args.name)
    lock = threading.Lock()
    frames: dict[str, list[tuple[int, int, int]]] = {t: [] for t in topics}
    moves: list[int] = []
    out_lock = threading.Lock()

    def emit(obj: dict) -> None:
        with out_lock:
            print(json.dumps(obj), flush=True)

    def on_frame(msg, topic: str) -> None:
        received = time.time_ns()  # the stamps' clock: one kernel for both namespaces
        with lock:
            frames[topic].append((contract.stamp_to_ns(msg.header.stamp), received, len(msg.data)))

    for topic in topics:
        kind, qos = _topic(topic)
        node.create_subscription(kind, topic, lambda m, t=topic: on_frame(m, t), qos)
    if args.moves:
        def on_move(_msg) -> None:
            with lock:
                moves.append(time.time_ns())

        node.create_subscription(contract.MOVE.type, contract.MOVE.name, on_move, contract.MOVE.qos_sub)
    if args.status:
        status = contract.LEARNER_STATUS

        def on_status(msg) -> None:
            emit({"status": {kv.key: kv.value for kv in msg.values}, "message": msg.message,
                  "t_ns": time.time_ns()})

        node.create_subscription(status.type, status.name, on_status, status.qos_sub)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    emit({"ready": args.name})
    try:
        line = sys.stdin.readline().split()
        if len(line) != 3 or line[0] != "window":
            return 0  # the benchmark went away before a window: nothing to report
        t0, t1 = int(line[1]), int(line[2])
        time.sleep(max(0.0, (t1 - time.time_ns()) / 1e9 + args.drain))
        with lock:
            inside = {t: [f for f in fs if t0 <= f[0] < t1] for t, fs in frames.items()}
            moved = [t for t in moves if t0 <= t < t1]
        result = {t: {"frames": fs, "publishers": node.count_publishers(t)} for t, fs in inside.items()}
        emit({"result": {**result, "moves": moved}} if args.moves else {"result": result})
        return 0
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
