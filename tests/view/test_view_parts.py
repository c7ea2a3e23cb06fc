"""The view's plain parts: frame dropping, step bookkeeping, the scene, the layout, the dry-run stack."""

from __future__ import annotations

import json
import threading
import time

import cv2
import numpy as np
import pytest

from ros_nodes.launcher import load_stack
from sslrl.bringup.dry_run import ReadOnlyBackend, dry_run_specs
from sslrl.view import topics
from sslrl.view.frames import FrameEncoder, encode_jpeg
from sslrl.view.layout import LAYOUT_PATH, layout_json
from sslrl.view.scene import Box, SceneState, scene_update
from sslrl.view.stack import adapt_stack
from sslrl.view.steps import StepTracker
from uarm.backend import ArmError, ArmRefused


def test_jpeg_round_trip():
    rgb = np.zeros((48, 64, 3), np.uint8)
    rgb[:, :32] = (255, 0, 0)
    decoded = cv2.cvtColor(cv2.imdecode(np.frombuffer(encode_jpeg(rgb), np.uint8), cv2.IMREAD_COLOR),
                           cv2.COLOR_BGR2RGB)
    assert decoded.shape == rgb.shape
    assert decoded[10, 5, 0] > 200 and decoded[10, 50, 0] < 50


def test_encoder_drops_instead_of_queueing_and_respects_the_rate():
    sent, watching = [], threading.Event()
    encoder = FrameEncoder(rate_hz=10.0)
    encoder.add("cam", lambda m: np.full((8, 8, 3), m, np.uint8), lambda jpeg, m: sent.append((time.monotonic(), m)),
                watching.is_set)
    encoder.start()
    try:
        for i in range(50):  # nobody watches: nothing is encoded
            encoder.offer("cam", i)
        time.sleep(0.3)
        assert sent == [] and encoder.stats()["cam"]["sent"] == 0
        watching.set()
        t0 = time.monotonic()
        while time.monotonic() - t0 < 1.0:  # 1 s of frames at ~1 kHz: at most ~10 + 1 go out
            encoder.offer("cam", 7)
            time.sleep(0.001)
        deadline = time.monotonic() + 5
        while not sent and time.monotonic() < deadline:
            time.sleep(0.05)
    finally:
        encoder.stop()
    stats = encoder.stats()["cam"]
    assert 1 <= len(sent) <= 13, len(sent)
    assert stats["dropped"] >= stats["received"] - len(sent) - 1
    gaps = np.diff([t for t, _ in sent])
    assert len(gaps) == 0 or gaps.min() >= 0.09


def test_step_tracker_pairs_moves_with_rewards_and_closes_episodes():
    t = StepTracker(max_step_m=0.01)
    ns = 1_000_000_000
    rewards = []
    for i in range(3):
        period = t.on_move(i * ns // 2, (0.01, 0.0, -0.005))
        assert (period is None) == (i == 0)
        t.on_result("uarm/move", True, i * ns // 2, i * ns // 2 + 100)
        assert t.on_reward(i * ns // 2 + 50, 5.0, 0.1, False) is None  # computed before the pose: not this step's
        rewards.append(t.on_reward(i * ns // 2 + 200, 1.0 if i == 2 else -1e-3, 0.02, i == 2))
        assert t.on_reward(i * ns // 2 + 300, 9.0, 0.1, False) is None  # one reward per step
    assert t.last_action == (1.0, 0.0, -0.5) and t.step_period_s == pytest.approx(0.5)
    assert [r.reward for r in rewards] == [-1e-3, -1e-3, 1.0]
    assert t.on_result("uarm/goal", True, 10 * ns, 10 * ns) == pytest.approx(1.0 - 2e-3)
    assert t.on_result("uarm/goal", True, 11 * ns, 11 * ns) is None  # the reset's further goals
    assert t.episodes == 1 and t.steps == 3
    t.on_result("uarm/move", False, 12 * ns, None)  # refused (dry run): the reward after the command counts
    assert t.refused == 1 and t.on_reward(12 * ns + 1, -1e-3, 0.2, False) is not None


def test_scene_holds_tip_cube_action_and_boxes_in_base_frame():
    state = SceneState(tip_m=np.array([0.2, 0.01, 0.1]), cube_m=np.array([0.25, 0.0, 0.0125]), action=(1.0, 0, 0),
                       move_box=Box("move_box", np.array([0.16, -0.11, 0.03]), np.array([0.28, 0.11, 0.14])),
                       keep_out=[Box("base", np.array([-0.1, -0.09, -0.01]), np.array([0.09, 0.09, 0.3]))])
    from foxglove.messages import SceneUpdate
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    schema = SceneUpdate.get_schema()
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(file)
    decoded = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    update = decoded.FromString(scene_update(state, 1_500_000_000).encode())
    entities = {e.id: e for e in update.entities}
    assert set(entities) == {"tip", "action", "cube", "move_box", "keep_out/0"}
    assert all(e.frame_id == "uarm_base" for e in update.entities)
    tip = entities["tip"].spheres[0].pose.position
    assert (tip.x, tip.y, tip.z) == pytest.approx((0.2, 0.01, 0.1))
    assert len(entities["move_box"].lines[0].points) == 24  # 12 edges
    end = entities["action"].lines[0].points[1]
    assert end.x == pytest.approx(0.25)


def _decoded_scene(state: SceneState) -> dict:
    from foxglove.messages import SceneUpdate
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    schema = SceneUpdate.get_schema()
    pool = descriptor_pool.DescriptorPool()
    for file in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(file)
    decoded = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    return {e.id: e for e in decoded.FromString(scene_update(state, 1_500_000_000).encode()).entities}


def test_scene_writes_the_target_nodes_refusal_and_greys_the_last_cube():
    reason = "no target: 2 cube-sized red blobs (a second red object in view)"
    entities = _decoded_scene(SceneState(cube_m=np.array([0.25, 0.0, 0.0125]), no_target=reason))
    assert entities["no_target"].texts[0].text == reason
    where = entities["no_target"].texts[0].pose.position
    assert (where.x, where.y) == pytest.approx((0.25, 0.0))  # written over the cube's last position
    assert entities["cube"].cubes[0].color.a < 0.5  # a ghost, not the red cube the reward comes from
    never_seen = _decoded_scene(SceneState(no_target="no target: no red blob"))
    assert set(never_seen) == {"no_target"} and never_seen["no_target"].texts[0].text == "no target: no red blob"
    found = _decoded_scene(SceneState(cube_m=np.array([0.25, 0.0, 0.0125])))
    assert "no_target" not in found and found["cube"].cubes[0].color.a > 0.5


def test_shipped_layout_is_what_the_foxglove_app_imports():
    """The app's LayoutData (what its "Export layout" writes): configById keyed PanelType!id, a mosaic tree of
    binary splits whose leaves are exactly those ids, and the app's own panel types."""
    data = json.loads(LAYOUT_PATH.read_text())
    assert set(data) == {"configById", "layout", "globalVariables", "userNodes", "playbackConfig"}
    leaves: list[str] = []

    def walk(node):
        if isinstance(node, str):
            leaves.append(node)
            return
        assert set(node) == {"direction", "first", "second", "splitPercentage"}, node
        assert node["direction"] in ("row", "column") and 0 < node["splitPercentage"] < 100
        walk(node["first"])
        walk(node["second"])

    walk(data["layout"])
    assert sorted(leaves) == sorted(data["configById"]) and len(set(leaves)) == len(leaves)
    kinds = {panel_id.split("!")[0] for panel_id in leaves}
    assert kinds == {"Image", "3D", "Plot", "Indicator", "CallService", "RawMessages"}
    calls = [c for i, c in data["configById"].items() if i.startswith("CallService!")]
    assert sorted(c["serviceName"] for c in calls) == sorted(topics.SERVICES)
    assert all(c["requestPayload"] == "{}" for c in calls)  # the one body a Trigger accepts besides none
    plots = [c for i, c in data["configById"].items() if i.startswith("Plot!")]
    assert all(p["enabled"] for c in plots for p in c["paths"])  # the app hides a series without it
    assert all(c.get("foxglovePanelTitle") for c in data["configById"].values())


def test_shipped_layout_is_the_generated_one_and_names_only_served_topics():
    assert LAYOUT_PATH.read_text() == layout_json(), "run: python -m sslrl.view.layout"
    text = LAYOUT_PATH.read_text()
    served = {*topics.IMAGE_TOPICS, topics.SCENE, topics.POSE, topics.REWARD, topics.DISTANCE, topics.EPISODE_RETURN,
              topics.STEP_PERIOD, topics.LEARNER, topics.HEALTH, topics.DRIVER, topics.OPERATOR_LOG,
              topics.TARGET_STATUS}
    named = set()

    def walk(node):
        if isinstance(node, dict):
            for key, value in node.items():
                if key in ("imageTopic", "topicPath", "serviceName") and isinstance(value, str):
                    named.add(value)
                elif key == "value" and isinstance(value, str) and value.startswith("/"):
                    named.add(value.split(".")[0])
                elif key == "topics" and isinstance(value, dict):
                    named.update(value)
                walk(value)
        elif isinstance(node, list):
            for item in node:
                walk(item)

    walk(json.loads(text))
    assert named - served - set(topics.SERVICES) == set()
    assert set(topics.SERVICES) <= named  # every operator service has its button
    # The recording's topics are the same names: the layout's images and plots open a bag too.
    from sslrl.recording import topics as bag

    assert {bag.image_topic("top"), bag.image_topic("front"), bag.REWARD, bag.DISTANCE, bag.POSE} <= named


def test_dry_run_stack_has_a_read_only_driver_and_no_reset():
    specs = dry_run_specs(load_stack("robot"))
    names = {s.name: s.module for s in specs}
    assert names["uarm_driver"] == "sslrl.bringup.dry_run" and "reset" not in names
    assert {"top_camera", "front_camera", "target", "calibration", "learner"} <= set(names)
    with pytest.raises(ValueError, match="separate arm driver"):
        dry_run_specs(load_stack("twin"))
    viewed = adapt_stack(load_stack("twin"), view_port=9000)
    assert viewed[-1].module == "sslrl.view.node" and viewed[-1].parameters["port"] == 9000
    assert viewed[-1].parameters["host"] == "127.0.0.1"
    assert viewed[-1].critical is False and all(s.critical for s in viewed[:-1])  # watching is not critical


def test_read_only_backend_refuses_motion_and_pump_on():
    calls = []

    class Fake:
        def set_pump(self, on):
            calls.append(("pump", on))

        def position_mm(self):
            return np.zeros(3)

        def health(self):
            return {"connected": "true"}

    backend = ReadOnlyBackend(Fake())
    with pytest.raises(ArmRefused, match="dry run"):
        backend.move_to(np.array([200.0, 0, 100]), 100.0)
    with pytest.raises(ArmError, match="dry run"):
        backend.set_pump(True)
    backend.set_pump(False)
    assert calls == [("pump", False)] and backend.health()["dry_run_refused"] == "2"
    assert backend.position_mm().tolist() == [0, 0, 0]


@pytest.mark.parametrize("args, message", [
    (["view", "--port", "70000"], "--port must be 0..65535"),
    (["jog", "z"], "needs a distance in mm"),
    (["jog", "touch-off", "5"], "touch-off takes no distance"),
    (["up", "twin", "--dry-run"], "--dry-run needs a stack with a separate arm driver node"),
])
def test_bad_command_lines_are_one_line_errors(args, message, capsys):
    from sslrl.cli import main

    code = main(args)  # in this process: each is refused before any node or process starts
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_a_view_on_the_learner_host_passes_the_robot_sides_jpeg_on_without_raw_frames():
    """camera_stream compressed (`sslrl view --compressed`): the camera channels are fed by
    /<camera>/image_raw/compressed, whose JPEG bytes reach the Foxglove channel as they are (no decode, no
    re-encode, no raw frame subscribed)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from sensor_msgs.msg import CompressedImage

    from ros_nodes import contract
    from sslrl.view import topics
    from sslrl.view.node import ViewNode
    from tests.ros.helpers import Probe, wait_for

    context = Context()
    rclpy.init(context=context)
    node = ViewNode(context=context, parameter_overrides=[
        Parameter("port", value=0), Parameter("niceness", value=0), Parameter("camera_stream", value="compressed"),
        Parameter("image_rate_hz", value=50.0)])
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    probe = Probe("jpeg_source")
    channel = topics.camera_image("top")
    sent = []
    try:
        assert node._feeds[channel] == contract.image_compressed("top").name
        stream = node.encoder.streams[channel]
        stream.publish, stream.wanted = (lambda jpeg, msg: sent.append(jpeg)), (lambda: True)
        node._viewers, node._viewers_changed = {(1, channel)}, True  # a viewer subscribes to the top camera
        node.between_spins()
        assert set(node._image_subs) == {contract.image_compressed("top").name}  # no raw frames
        jpeg = encode_jpeg(np.full((24, 32, 3), 90, np.uint8))
        topic = contract.image_compressed("top")
        pub = probe.node.create_publisher(topic.type, topic.name, topic.qos_pub)
        msg = CompressedImage(format="jpeg", data=jpeg)

        def delivered():
            pub.publish(msg)
            executor.spin_once(timeout_sec=0.05)
            return sent
        wait_for(delivered, 20, "the JPEG on the view's camera channel")
        assert sent[0] == jpeg
    finally:
        probe.close()
        node.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
