"""``sslrl status``: which nodes run, which of the stack's topics exist, who publishes and subscribes, and
the measured rate of each, through the rclpy graph API (no ros2 CLI needed)."""

from __future__ import annotations

import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from ros_nodes import contract
from ros_nodes.launcher import stack_environment


def print_status(seconds: float = 2.0) -> int:
    import os

    for key, value in stack_environment().items():
        if key.startswith(("ROS_", "FASTRTPS")):
            os.environ.setdefault(key, value)
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("sslrl_status", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    counts = {t.name: 0 for t in contract.TOPICS}
    for topic in contract.TOPICS:
        node.create_subscription(topic.type, topic.name, lambda _m, n=topic.name: counts.__setitem__(n, counts[n] + 1),
                                 topic.qos_sub)
    try:
        end = time.monotonic() + max(seconds, 0.5)
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        names = sorted(f"{ns.rstrip('/')}/{n}" for n, ns in node.get_node_names_and_namespaces() if n != "sslrl_status")
        print(f"nodes ({len(names)}): {', '.join(names) or 'none'}")
        print(f"{'topic':28s} {'type':34s} {'pubs':>4s} {'subs':>4s} {'rate Hz':>8s}")
        for topic in contract.TOPICS:
            pubs = node.count_publishers(topic.name)
            subs = node.count_subscribers(topic.name) - 1  # minus this probe
            type_name = f"{topic.type.__module__.split('.')[0]}/{topic.type.__name__}"
            print(f"{topic.name:28s} {type_name:34s} {pubs:4d} {subs:4d} {counts[topic.name] / seconds:8.1f}")
        services = {name for name, _ in node.get_service_names_and_types()}
        for service in contract.SERVICES:
            print(f"{service.name:28s} service {'up' if service.name in services else 'DOWN'}")
        return 0 if names else 1
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
