"""``sslrl status``: which nodes run, which of the stack's topics exist, who publishes and subscribes, and
the measured rate of each, through the rclpy graph API (no ros2 CLI needed); then the learner's state
(``/learner/status``) and the arm's stop latch (``/uarm/latch``), both latched topics, so their last value."""

from __future__ import annotations

import time

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from ros_nodes import contract
from ros_nodes.launcher import stack_environment
from ros_nodes.link_meter import format_rate


def print_status(seconds: float = 2.0, network: dict[str, str] | None = None) -> int:
    """``network``: the link's environment (``sslrl status --robot-host HOST``), over this process's."""
    import os

    os.environ.update({k: v for k, v in stack_environment(network=network).items()
                       if k.startswith(("ROS_", "FASTRTPS"))})
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("sslrl_status", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    counts = {t.name: 0 for t in contract.TOPICS}
    last: dict[str, object] = {}

    def on_message(msg, name: str) -> None:
        counts[name] += 1
        last[name] = msg

    for topic in contract.TOPICS:
        node.create_subscription(topic.type, topic.name, lambda m, n=topic.name: on_message(m, n), topic.qos_sub)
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
        print(learner_line(last.get(contract.LEARNER_STATUS.name)))
        link = link_line(last.get(contract.LEARNER_STATUS.name))
        if link:
            print(link)
        print(latch_line(last.get(contract.LATCH.name)))
        return 0 if names else 1
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def learner_line(msg) -> str:
    """The learner's last /learner/status: state, what happened, what to do."""
    if msg is None:
        return f"learner: no {contract.LEARNER_STATUS.name} (no learner running)"
    values = {kv.key: kv.value for kv in msg.values}
    action = values.get("action", "none")
    line = f"learner: {values.get('state', '?')}: {msg.message}" + (f"; operator: {action}" if action != "none" else "")
    shown = ("env_step", "faults", "late_steps", "step_p50_s", "step_p95_s", "clock_offset_s")
    extra = [f"{k} {values[k]}" for k in shown if k in values]
    return line + (f" [{', '.join(extra)}]" if extra else "")


def link_line(msg) -> str | None:
    """The learner's link, each way, from its /learner/status (rx_bytes_per_s, tx_bytes_per_s), or None."""
    values = {kv.key: kv.value for kv in msg.values} if msg is not None else {}
    if "rx_bytes_per_s" not in values or "tx_bytes_per_s" not in values:
        return None
    rx, tx = float(values["rx_bytes_per_s"]), float(values["tx_bytes_per_s"])
    if values.get("split") == "remote-local":
        return (f"link: in {format_rate(rx)}, out {format_rate(tx)} (the actor's /split messages, last 3 s; policy "
                f"v{values.get('policy_version', '?')}, {values.get('unacknowledged', '?')} items unacknowledged)")
    return f"link: in {format_rate(rx)}, out {format_rate(tx)} (the learner's messages, last 3 s)"


def latch_line(msg) -> str:
    """The arm's stop latch from /uarm/latch: engaged (by whom, why) or released."""
    if msg is None:
        return f"latch: no {contract.LATCH.name} (no driver or twin running)"
    state = "ENGAGED" if msg.level != msg.OK else "released"
    return f"latch: {state}: {msg.message}" + ("; `sslrl resume` releases it" if msg.level != msg.OK else "")
