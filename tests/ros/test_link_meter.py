"""The learner's link each way: LinkMeter counts each message's serialized size over a sliding window, the env
meters every message it receives and publishes, /learner/status carries the two rates and `sslrl status` prints
them."""

from __future__ import annotations

import time

import numpy as np
from geometry_msgs.msg import Vector3Stamped
from rclpy.serialization import serialize_message

from ros_nodes import contract
from ros_nodes.images import to_msg
from ros_nodes.link_meter import LinkMeter, format_rate
from tests.ros.helpers import Probe, wait_for


def test_the_meter_counts_serialized_bytes_over_a_sliding_window():
    now = [100.0]
    meter = LinkMeter(window_s=3.0, clock=lambda: now[0])
    frame = to_msg(np.zeros((48, 48, 3), np.uint8), Vector3Stamped().header.stamp, "top_camera")
    move = Vector3Stamped()
    size, move_size = len(serialize_message(frame)), len(serialize_message(move))
    assert size > 48 * 48 * 3
    for _ in range(10):  # 10 frames a second for 4 s, one move a second
        for _ in range(10):
            meter.received(frame)
            now[0] += 0.1
        meter.sent(move)
    rates = meter.rates()
    assert set(rates) == {"rx_bytes_per_s", "tx_bytes_per_s"}
    assert abs(rates["rx_bytes_per_s"] - 10 * size) <= size / 3 + 1  # the last 3 s: 30 (+-1) frames / 3 s
    assert abs(rates["tx_bytes_per_s"] - move_size) <= move_size / 3 + 1
    now[0] += 10.0  # silence: the window empties
    assert meter.rates() == {"rx_bytes_per_s": 0.0, "tx_bytes_per_s": 0.0}
    assert meter.rx_bytes == 100 * size and meter.tx_bytes == 10 * move_size
    assert [format_rate(b) for b in (612_400, 1_230, 35, 2_100_000)] == ["612 kB/s", "1.2 kB/s", "35 B/s", "2.1 MB/s"]


def wait_for_or_none(predicate, timeout: float):
    try:
        return wait_for(predicate, timeout, "")
    except AssertionError:
        return None


def test_the_env_meters_what_it_receives_and_sends_and_its_status_carries_the_rates():
    from ros_nodes.ros_env import RosReacherEnv
    from ros_nodes.status import link_line

    camera = Probe("link_camera")
    topic = contract.image_small("top")
    pub = camera.node.create_publisher(topic.type, topic.name, topic.qos_pub)
    statuses = []
    camera.node.create_subscription(contract.LEARNER_STATUS.type, contract.LEARNER_STATUS.name, statuses.append,
                                    contract.LEARNER_STATUS.qos_sub)
    frame = to_msg(np.full((48, 48, 3), 7, np.uint8), camera.node.get_clock().now().to_msg(), "top_camera")
    env = RosReacherEnv(node_name="learner_link_test")
    try:
        wait_for(lambda: pub.get_subscription_count() > 0, 20, "the env's frame subscription")
        size = len(serialize_message(frame))
        metered, deadline = 0, time.monotonic() + 30
        while metered < 20:  # one at a time: the sensor-data subscription is best effort and keeps the newest few
            assert time.monotonic() < deadline, f"{metered} of 20 frames metered"
            before = env.link.rx_bytes
            pub.publish(frame)
            arrived = wait_for_or_none(lambda b=before: env.link.rx_bytes > b, 1.0)
            if arrived:  # (one lost in discovery may arrive late, with the next)
                delta = env.link.rx_bytes - before
                assert delta % size == 0, (delta, size)  # each frame counts its serialized size
                metered += delta // size
        env.status.publish("running", "metered")  # /learner/status is sent, and counted, too
        assert env.link.tx_bytes > 0
        values = wait_for(lambda: next(({kv.key: kv.value for kv in m.values} for m in reversed(statuses)
                                        if any(kv.key == "rx_bytes_per_s" for kv in m.values)), None),
                          10, "a /learner/status with the link's rates")
        assert float(values["rx_bytes_per_s"]) >= size / 3.0  # at least a frame in the last 3 s (the math: above)
        line = link_line(statuses[-1])
        assert line.startswith("link: in ") and " kB/s, out " in line, line
    finally:
        env.close()
        camera.close()
