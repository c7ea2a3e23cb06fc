"""``sslrl snapshot``: the newest camera and debug images of a running stack as PNG files, for a person without a
ROS image viewer."""

from __future__ import annotations

import os
import re
import threading
import time
from pathlib import Path

from ros_nodes.launcher import stack_environment


def snapshot_topics() -> list:
    from ros_nodes import contract

    return [*(contract.image_raw(c) for c in contract.CAMERAS), contract.TARGET_DEBUG, contract.CALIBRATION_DEBUG]


def take_snapshot(out_dir: str | Path, seconds: float = 3.0) -> dict[str, Path | None]:
    """Listen ``seconds`` to every image topic of :func:`snapshot_topics` (stopping early once each has a frame),
    write the newest frame of each as ``<topic>.png``; topics that sent nothing map to None."""
    import imageio.v2 as imageio
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from ros_nodes.images import from_msg

    os.environ.update({k: v for k, v in stack_environment().items() if k.startswith(("ROS_", "FASTRTPS"))})
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    topics = snapshot_topics()
    latest: dict[str, object] = {}
    cond = threading.Condition()

    def store(name: str, msg) -> None:
        with cond:
            latest[name] = msg
            cond.notify_all()

    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("sslrl_snapshot", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    for topic in topics:
        node.create_subscription(topic.type, topic.name, lambda m, n=topic.name: store(n, m), topic.qos_sub)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        deadline = time.monotonic() + seconds
        with cond:
            while len(latest) < len(topics) and (remaining := deadline - time.monotonic()) > 0:
                cond.wait(remaining)
            got = dict(latest)
    finally:
        executor.shutdown()
        spinner.join(timeout=5.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    written: dict[str, Path | None] = {}
    for topic in topics:
        msg = got.get(topic.name)
        if msg is None:
            written[topic.name] = None
            continue
        path = out / (re.sub(r"[^A-Za-z0-9]+", "_", topic.name).strip("_") + ".png")
        imageio.imwrite(path, from_msg(msg))
        written[topic.name] = path
    return written
