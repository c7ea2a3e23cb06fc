"""``sslrl view``: a thin rclpy node that republishes the running stack on a Foxglove WebSocket server.

It subscribes to the stack's topics (names from ``ros_nodes.contract``) and logs them on foxglove-sdk channels
(names in ``sslrl.view.topics``); it serves the operator's services, each of which calls the stack's own ROS
services. JPEG encoding happens here, rate-limited and dropping frames (``sslrl.view.frames``), so a viewer costs
the control loop nothing but this process's share of the CPU.

The public port is ``sslrl.view.gate``: it refuses foreign browser origins and serves the operator's services only
to a connection that presents the control token (``$SSLRL_VIEW_TOKEN``, else one made and printed at start). Bound
beyond loopback, the view is read-only unless ``control`` is true and a token is given in ``$SSLRL_VIEW_TOKEN``.

Parameters: host (127.0.0.1), port (8765; 0 picks a free one), control, allowed_origins, image_rate_hz,
jpeg_quality, camera_stream (small: the learner's frames, as a recording holds them; raw: 640x480), niceness,
scene_rate_hz, cube_size_m, max_step_m, call_timeout_s, reset_timeout_s. The home service's pose is the safety
geometry's (``uarm.safety``).
"""

from __future__ import annotations

import json
import os
import secrets
import sys
import threading
import time
from dataclasses import dataclass

import foxglove
import numpy as np
from foxglove.channels import CompressedImageChannel, SceneUpdateChannel
from foxglove.messages import CompressedImage, Timestamp
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from ros_nodes import contract
from ros_nodes.arm_client import RosArm
from ros_nodes.images import from_msg
from ros_nodes.node_main import run_node
from ros_nodes.params import declare_settings
from ros_nodes.service_call import ServiceTimeout, ServiceUnavailable, call_service
from sslrl.view import topics
from sslrl.view.frames import FrameEncoder
from sslrl.view.gate import FOXGLOVE_ORIGINS, GateService, Peer, ViewGate
from sslrl.view.geometry import query_driver_geometry
from sslrl.view.scene import Box, SceneState, scene_update
from sslrl.view.steps import StepTracker
from sslrl_core.settings import setting
from uarm.safety import load_safety_geometry

DRIVER_NODES = ("uarm_driver", "twin")
_VALUE_SCHEMA = {"type": "object", "properties": {"data": {"type": "number"}}}
_POINT_SCHEMA = {"type": "object", "properties": {
    "header": {"type": "object", "properties": {"stamp": {"type": "object", "properties": {
        "sec": {"type": "integer"}, "nanosec": {"type": "integer"}}}, "frame_id": {"type": "string"}}},
    "point": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"},
                                                "z": {"type": "number"}}}}}
TOKEN_ENV = "SSLRL_VIEW_TOKEN"
# The operator's services as the ws-protocol advertises them (the form foxglove-sdk's own server sends).
_TRIGGER_ADVERTISEMENT = {
    "type": "std_srvs/Trigger",
    "request": {"encoding": "json", "schemaName": "sslrl.view.Request", "schemaEncoding": "jsonschema",
                "schema": json.dumps({"type": "object", "maxProperties": 0})},
    "response": {"encoding": "json", "schemaName": "sslrl.view.Response", "schemaEncoding": "jsonschema",
                 "schema": json.dumps({"type": "object", "properties": {"success": {"type": "boolean"},
                                                                        "message": {"type": "string"}}})}}


def _ns(stamp) -> int:
    return contract.stamp_to_ns(stamp)


def is_loopback(host: str) -> bool:
    return host == "localhost" or host == "::1" or host.startswith("127.")


def control_token(host: str, control: bool, given: str | None) -> str | None:
    """The token that grants the operator's services, or None (read-only). On loopback: the given one, else a fresh
    one (printed at start). Beyond loopback: only with ``control`` and a given token."""
    if is_loopback(host):
        return given or secrets.token_urlsafe(18)
    return given if control and given else None


def _header(stamp) -> dict:
    return {"stamp": {"sec": int(stamp.sec), "nanosec": int(stamp.nanosec)}, "frame_id": contract.BASE_FRAME}


@dataclass(frozen=True)
class ViewNodeConfig:
    """The view node's parameters, with units and bounds (``declare_settings`` makes and checks them)."""

    host: str = setting("127.0.0.1", help="address the WebSocket server binds to (0.0.0.0: every interface)",
                        flag=None)
    port: int = setting(8765, help="WebSocket port (0: any free port, printed at start)", low=0, high=65535,
                        flag=None)
    control: bool = setting(False, help="bound beyond loopback, serve the operator's services to connections with "
                            f"the token of ${TOKEN_ENV} (without both: read-only)", flag=None)
    allowed_origins: list[str] = setting(default_factory=lambda: list(FOXGLOVE_ORIGINS), flag=None,
                                         help="browser origins allowed to connect (no Origin, a native client, "
                                              "always is)")
    image_rate_hz: float = setting(5.0, help="most JPEG frames per second per image stream", unit="Hz", low=0,
                                   low_open=True, high=60, flag=None)
    camera_stream: str = setting("small", help="camera views from the learner's small frames (small: what a "
                                 "recording holds, cheap), the native frames (raw: 640x480) or the robot side's "
                                 "JPEG of them (compressed: /<camera>/image_raw/compressed passed on as it is, for a "
                                 "view on the learner host: no raw frame crosses the link)",
                                 choices=("small", "raw", "compressed"), flag=None)
    niceness: int = setting(10, help="CPU priority below the stack's nodes (0: same), so viewing yields the CPU "
                            "to the control loop", low=0, flag=None)
    jpeg_quality: int = setting(80, help="JPEG quality", low=1, high=100, flag=None)
    scene_rate_hz: float = setting(10.0, help="3-D scene updates per second", unit="Hz", low=0, low_open=True,
                                   flag=None)
    cube_size_m: float = setting(0.025, help="cube side drawn in the scene", unit="m", low=0, low_open=True,
                                 flag=None)
    max_step_m: float = setting(0.015, help="the learner's max_step_m (moves -> actions in [-1, 1])", unit="m",
                                low=0, low_open=True, flag=None)
    call_timeout_s: float = setting(10.0, help="how long a service call may take", unit="s", low=0, low_open=True,
                                    flag=None)
    reset_timeout_s: float = setting(180.0, help="how long the reset service may take", unit="s", low=0,
                                     low_open=True, flag=None)


class ViewNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("view", **kwargs)

        p, _ = declare_settings(self, ViewNodeConfig)  # a bad value: a one-line ValueError naming it
        self.host, self.port = p["host"], p["port"]
        token = control_token(self.host, p["control"], os.environ.get(TOKEN_ENV) or None)
        services = [GateService(name, _TRIGGER_ADVERTISEMENT, self._handler(name)) for name in topics.SERVICES]
        # The public port first: a taken one is a one-line refusal before anything else has started.
        self.gate = ViewGate(self.host, self.port, 0, services, list(p["allowed_origins"]), token,
                             self.get_logger())
        try:
            public_port = self.gate.start()
        except OSError as exc:
            self.gate.stop()
            raise ValueError(f"cannot serve the view on {self.host}:{self.port}: {exc.strerror or exc} (another "
                             "view running? choose another port: --port / --view-port)") from None
        image_rate_hz, camera_stream, niceness = p["image_rate_hz"], p["camera_stream"], p["niceness"]
        quality, scene_rate_hz = p["jpeg_quality"], p["scene_rate_hz"]
        self.cube_size_m, self.max_step_m = p["cube_size_m"], p["max_step_m"]
        self.call_timeout_s, self.reset_timeout_s = p["call_timeout_s"], p["reset_timeout_s"]
        if niceness > 0:
            os.nice(min(int(niceness), 19))
        camera_topic = {"small": contract.image_small, "raw": contract.image_raw,
                        "compressed": contract.image_compressed}[camera_stream]

        group = ReentrantCallbackGroup()
        self._lock = threading.Lock()
        self.state = SceneState(cube_size_m=self.cube_size_m)
        self.tracker = StepTracker(max_step_m=self.max_step_m)
        self.paused: bool | None = None  # as last set from this view (the learner does not publish it)
        self.estopped = False
        self.driver_values: dict[str, str] = {}
        self.pump_status: int | None = None
        self.latch: dict | None = None
        self.counts: dict[str, int] = {}
        self.calls: list[dict] = []

        self.encoder = FrameEncoder(image_rate_hz, quality)
        self.image_channels = {name: CompressedImageChannel(name) for name in topics.IMAGE_TOPICS}
        self.scene_channel = SceneUpdateChannel(topics.SCENE)
        self.json_channels = {name: foxglove.Channel(name, schema=schema) for name, schema in (
            (topics.POSE, _POINT_SCHEMA), (topics.TARGET, _POINT_SCHEMA), (topics.REWARD, _VALUE_SCHEMA),
            (topics.DISTANCE, _VALUE_SCHEMA), (topics.EPISODE_RETURN, _VALUE_SCHEMA),
            (topics.STEP_PERIOD, _VALUE_SCHEMA), (topics.SUCCESS, {"type": "object"}),
            (topics.ACTION, {"type": "object"}), (topics.EPISODE, {"type": "object"}),
            (topics.LEARNER, {"type": "object"}), (topics.HEALTH, {"type": "object"}),
            (topics.DRIVER, {"type": "object"}), (topics.TARGET_STATUS, {"type": "object"}),
            (topics.OPERATOR_LOG, {"type": "object"}))}
        self._mask_detector = None

        # Image streams: the callback hands the message over; decoding and JPEG run on the encoder thread. A ROS
        # image topic is subscribed only while a viewer subscribes to a channel it feeds (no image transport, and
        # no debug drawing in the target node, while nobody watches).
        self._image_topics = {t.name: t for c in contract.CAMERAS for t in (camera_topic(c), contract.image_raw(c))}
        self._image_topics.update({t.name: t for t in (contract.TARGET_DEBUG, contract.CALIBRATION_DEBUG)})
        target_camera = contract.image_raw(contract.CAMERAS[0]).name
        self._feeds = {topics.camera_image(c): camera_topic(c).name for c in contract.CAMERAS}
        self._feeds.update({topics.TARGET_DEBUG: contract.TARGET_DEBUG.name,
                            topics.CALIBRATION_DEBUG: contract.CALIBRATION_DEBUG.name,
                            topics.TARGET_MASK: target_camera})
        for channel_name in self._feeds:
            to_image = self._mask if channel_name == topics.TARGET_MASK else from_msg
            jpeg = self._image_topics[self._feeds[channel_name]].type is contract.image_compressed("top").type
            self.encoder.add(channel_name, to_image, self._publisher(channel_name),
                             self.image_channels[channel_name].has_sinks,
                             jpeg_of=(lambda m: bytes(m.data)) if jpeg else None)
        self._viewers: set[tuple[int, str]] = set()
        self._image_subs: dict[str, object] = {}  # touched only by the spinning thread (between_spins)
        self._subs_lock = threading.Lock()
        self._viewers_changed = False
        self._wake = self.create_guard_condition(lambda: None)  # ends the executor's wait when viewers change
        for name in self._image_topics:
            self.counts[name] = 0

        self._subscribe(contract.POSE, self._on_pose, group)
        self._subscribe(contract.TARGET, self._on_target, group)
        self._subscribe(contract.TARGET_STATUS, self._on_target_status, group)
        self._subscribe(contract.REWARD, self._on_reward, group)
        self._subscribe(contract.MOVE, self._on_move, group)
        self._subscribe(contract.COMMAND_RESULT, self._on_result, group)
        self._subscribe(contract.DRIVER_STATUS, self._on_driver_status, group)
        self._subscribe(contract.PUMP_STATUS, lambda m: setattr(self, "pump_status", int(m.data)), group)

        self.arm = RosArm(self, timeout_s=self.call_timeout_s)
        self.service_clients = {s.name: self.create_client(s.type, s.name, callback_group=group) for s in (
            contract.ARM_ESTOP, contract.LEARNER_PAUSE, contract.PUMP, contract.RESET, contract.ARM_RELEASE)}
        self._subscribe(contract.LATCH, self._on_latch, group)  # the driver's stop latch
        self.learner_status: dict | None = None  # what the learner says of itself (/learner/status)
        self._subscribe(contract.LEARNER_STATUS, self._on_learner_status, group)
        self._geometry_from = None
        self.create_timer(1.0, self._publish_health, callback_group=group)
        self.create_timer(1.0 / scene_rate_hz, self._publish_scene, callback_group=group)
        self.create_timer(2.0, self._fetch_geometry, callback_group=group)

        self.encoder.start()
        # The SDK's server carries the data only, on a loopback port of its own behind the gate (no services).
        self.server = foxglove.start_server(name="sslrl", host="127.0.0.1", port=0, supported_encodings=["json"],
                                            server_listener=self)
        self.gate.upstream_port = self.server.port
        url = f"ws://{self.host}:{public_port}"
        self.get_logger().info(f"Foxglove WebSocket server on {url} (Foxglove: Open connection -> Foxglove "
                               "WebSocket; layout config/foxglove/sslrl.json); browser origins allowed: "
                               f"{', '.join(p['allowed_origins'])}")
        print(f"view: listening on {url}", flush=True)
        if token is None:
            print("view: READ-ONLY (bound beyond loopback: the operator's services need --control and a token)",
                  flush=True)
        else:
            print(f"view: control (e-stop, resume, reset, ...) with the token: {url}/?token={token}", flush=True)

    # --- wiring ---------------------------------------------------------------------------------------
    def _subscribe(self, topic, callback, group) -> None:
        self.counts[topic.name] = 0

        def counted(msg):
            self.counts[topic.name] += 1
            callback(msg)

        self.create_subscription(topic.type, topic.name, counted, topic.qos_sub, callback_group=group)

    def _publisher(self, channel_name: str):
        channel = self.image_channels[channel_name]

        def publish(jpeg: bytes, msg) -> None:
            stamp = msg.header.stamp
            channel.log(CompressedImage(timestamp=Timestamp(sec=int(stamp.sec), nsec=int(stamp.nanosec)),
                                        frame_id=msg.header.frame_id, data=jpeg, format="jpeg"))
        return publish

    # --- viewers' subscriptions (foxglove ServerListener) ---------------------------------------------
    # The foxglove server calls these from its own thread. They only record who watches what and wake the
    # executor; the ROS subscriptions are created and destroyed in ``between_spins``, on the spinning thread.
    def on_subscribe(self, client, channel) -> None:
        with self._subs_lock:
            self._viewers.add((client.id, channel.topic))
            self._viewers_changed = True
        self._wake.trigger()

    def on_unsubscribe(self, client, channel) -> None:
        with self._subs_lock:
            self._viewers.discard((client.id, channel.topic))
            self._viewers_changed = True
        self._wake.trigger()

    def between_spins(self) -> None:
        """Subscribe the ROS image topics that feed a watched channel, unsubscribe the rest (run_node calls this
        between the executor's waits)."""
        with self._subs_lock:
            if not self._viewers_changed:
                return
            self._viewers_changed = False
            wanted = {self._feeds[t] for _, t in self._viewers if t in self._feeds}
        for name in wanted - set(self._image_subs):
            topic = self._image_topics[name]
            self._image_subs[name] = self.create_subscription(
                topic.type, topic.name, lambda m, n=name: self._on_image(n, m), topic.qos_sub)
        for name in set(self._image_subs) - wanted:
            self.destroy_subscription(self._image_subs.pop(name))

    def _on_image(self, ros_topic: str, msg) -> None:
        self.counts[ros_topic] += 1
        for channel_name, source in self._feeds.items():
            if source == ros_topic:
                self.encoder.offer(channel_name, msg)

    def _mask(self, msg) -> np.ndarray:
        if self._mask_detector is None:
            from calibration.target import TargetDetector

            self._mask_detector = TargetDetector()
        return self._mask_detector.mask(from_msg(msg))

    def _log(self, channel: str, message: dict, stamp_ns: int | None = None) -> None:
        self.json_channels[channel].log(message, log_time=stamp_ns)

    # --- stack topics ---------------------------------------------------------------------------------
    def _on_pose(self, msg) -> None:
        with self._lock:
            self.state.tip_m = np.array([msg.point.x, msg.point.y, msg.point.z])
        self._log(topics.POSE, {"header": _header(msg.header.stamp), "point": {
            "x": msg.point.x, "y": msg.point.y, "z": msg.point.z}}, _ns(msg.header.stamp))

    def _on_target(self, msg) -> None:
        with self._lock:
            self.state.cube_m = np.array([msg.point.x, msg.point.y, msg.point.z])
        self._log(topics.TARGET, {"header": _header(msg.header.stamp), "point": {
            "x": msg.point.x, "y": msg.point.y, "z": msg.point.z}}, _ns(msg.header.stamp))

    def _on_target_status(self, msg) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        found = values.get("found") == "True"
        with self._lock:
            self.state.no_target = None if found else msg.message
        self._log(topics.TARGET_STATUS, {"found": found, "held": values.get("held") == "True",
                                         "message": msg.message, "camera": msg.hardware_id})

    def _on_move(self, msg) -> None:
        stamp = _ns(msg.header.stamp)
        with self._lock:
            period = self.tracker.on_move(stamp, (msg.vector.x, msg.vector.y, msg.vector.z))
            self.state.action = self.tracker.last_action
        self._log(topics.ACTION, {"data": list(self.tracker.last_action)}, stamp)
        if period is not None:
            self._log(topics.STEP_PERIOD, {"data": period}, stamp)

    def _on_result(self, msg) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        try:
            command_ns = contract.str_to_ns(values.get("command_stamp", "0.0"))
            reached_ns = contract.str_to_ns(values["reached_stamp"]) if "reached_stamp" in values else None
        except ValueError:
            return
        with self._lock:
            finished = self.tracker.on_result(msg.name, msg.level == msg.OK, command_ns, reached_ns)
        if finished is not None:
            self._log(topics.EPISODE_RETURN, {"data": finished}, command_ns)
            self._log(topics.EPISODE, {"data": "truncated"}, command_ns)

    def _on_reward(self, msg) -> None:
        if not msg.status:
            return
        values = {kv.key: kv.value for kv in msg.status[0].values}
        try:
            reward, distance = float(values["reward"]), float(values["distance_m"])
        except (KeyError, ValueError):
            return
        success = values.get("success") == "True"
        stamp = _ns(msg.header.stamp)
        if np.isfinite(distance):
            self._log(topics.DISTANCE, {"data": distance}, stamp)
        with self._lock:
            step = self.tracker.on_reward(stamp, reward, distance, success)
        if step is not None:
            self._log(topics.REWARD, {"data": step.reward}, stamp)
            self._log(topics.SUCCESS, {"data": step.success}, stamp)

    def _on_latch(self, msg) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        with self._lock:
            self.latch = {"engaged": values.get("engaged") == "true", "source": values.get("source", ""),
                          "reason": values.get("reason", ""), "message": msg.message}
            self.state.stopped = self.latch["engaged"]

    def _on_learner_status(self, msg) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        with self._lock:
            self.learner_status = {"state": values.get("state", ""), "message": msg.message,
                                   "action": values.get("action", ""), "values": values}

    def _on_driver_status(self, msg) -> None:
        if not msg.status:
            return
        status = msg.status[0]
        values = {kv.key: kv.value for kv in status.values}
        with self._lock:
            self.driver_values = values
            self.state.stopped = values.get("latch") == "engaged" or bool(self.latch and self.latch["engaged"])
        self._log(topics.DRIVER, {"level": int.from_bytes(status.level, "little") if isinstance(status.level, bytes)
                                  else int(status.level), "message": status.message, "values": values,
                                  "stopped": self.state.stopped, "latch": self.latch,
                                  "estop_from_view": self.estopped,
                                  "pump_status": self.pump_status},
                  _ns(msg.header.stamp))

    # --- periodic -------------------------------------------------------------------------------------
    def _publish_scene(self) -> None:
        if not self.scene_channel.has_sinks():
            return
        with self._lock:
            update = scene_update(self.state, time.time_ns())
        self.scene_channel.log(update)

    def _publish_health(self) -> None:
        nodes = sorted(f"{ns.rstrip('/')}/{n}" for n, ns in self.get_node_names_and_namespaces()
                       if n != self.get_name())
        counts, self.counts = self.counts, dict.fromkeys(self.counts, 0)
        with self._lock:
            t = self.tracker
            learner = {"running": any(n.endswith("/learner") for n in nodes),
                       "paused": self.paused, "estopped": self.estopped, "steps_seen": t.steps,
                       "episodes_seen": t.episodes, "refused_moves": t.refused, "episode_steps": t.episode_steps,
                       "episode_return_so_far": t.episode_return, "last_episode_return": t.last_episode_return,
                       "step_period_s": t.step_period_s, "status": self.learner_status}
        self._log(topics.LEARNER, learner)
        self._log(topics.HEALTH, {"nodes": nodes, "topic_rates_hz": counts, "images": self.encoder.stats(),
                                  "viewer_services": list(topics.SERVICES)})

    def _fetch_geometry(self) -> None:
        """The move box, workspace and keep-out volumes as the running driver enforces them (once)."""
        if self._geometry_from is not None:
            return
        try:
            geometry = query_driver_geometry(self, timeout_s=1.0)
        except Exception as exc:  # a bad safety file or an odd driver must not end the view: say it, try again
            self.get_logger().error(f"cannot read the driver's geometry: {type(exc).__name__}: {exc}",
                                    throttle_duration_sec=30.0)
            return
        if geometry is None:
            return
        with self._lock:
            self.state.move_box = Box("move_box", geometry.move_low, geometry.move_high)
            self.state.workspace = Box("workspace", geometry.workspace_low, geometry.workspace_high)
            self.state.keep_out = [Box(name, low, high) for name, low, high in geometry.keep_out]
        self._geometry_from = geometry.driver
        self.get_logger().info(f"workspace, move box and keep-out volumes of /{geometry.driver} ({geometry.source})")

    # --- operator services ----------------------------------------------------------------------------
    def _handler(self, name: str):
        """The call of one operator service by a client the gate let through (token and request checked)."""
        def handle(peer: Peer) -> tuple[bool, str]:
            t0 = time.monotonic()
            try:
                ok, message = self._operate(name)
            except Exception as exc:  # say what failed; the view stays up
                ok, message = False, f"{type(exc).__name__}: {exc}"
            entry = {"service": name, "client": peer.id, "address": peer.address, "origin": peer.origin,
                     "success": ok, "message": message, "seconds": round(time.monotonic() - t0, 3),
                     "time": time.time()}
            self.calls.append(entry)
            self._log(topics.OPERATOR_LOG, entry)
            line = f"operator {name} from {peer}: {'OK' if ok else 'FAILED'}: {message}"
            if ok:
                self.get_logger().warning(line)
            else:
                self.get_logger().error(line)
            return ok, message
        return handle

    def _call(self, service, request, timeout_s: float | None = None, wait_s: float = 2.0) -> tuple[bool, str]:
        timeout_s = timeout_s or self.call_timeout_s
        try:
            response = call_service(self.service_clients[service.name], request, timeout_s, wait_s=wait_s)
        except ServiceUnavailable:
            return False, f"{service.name} is not available"
        except ServiceTimeout:
            return False, f"{service.name} did not answer in {timeout_s:g} s"
        return bool(response.success), f"{service.name}: {response.message}"

    def _set_paused(self, paused: bool, wait_s: float = 2.0) -> tuple[bool, str]:
        ok, message = self._call(contract.LEARNER_PAUSE, contract.LEARNER_PAUSE.type.Request(data=paused),
                                 wait_s=wait_s)
        if ok:
            self.paused = paused
        return ok, message

    def _operate(self, name: str) -> tuple[bool, str]:
        trigger = contract.STOP.type.Request
        if name == "/sslrl/estop":  # as `sslrl estop`: the arm's latched stop, then the learner's pause
            self.estopped = True
            ok, message = self._call(contract.ARM_ESTOP, trigger())
            learner = self._set_paused(True, wait_s=2.0)
            return ok, f"{message}; learner: {learner[1]}"
        if name == "/sslrl/resume":  # as `sslrl resume`: release the latch, then resume the learner
            ok, message = self._call(contract.ARM_RELEASE, trigger())
            if ok:
                self.estopped = False
            return ok, f"{message}; learner: {self._set_paused(False, wait_s=2.0)[1]}"
        if name == "/sslrl/pause_learner":
            return self._set_paused(True)
        if name == "/sslrl/resume_learner":
            return self._set_paused(False)
        if name == "/sslrl/pump_off":
            return self._call(contract.PUMP, contract.PUMP.type.Request(data=False))
        if name == "/sslrl/reset":
            return self._call(contract.RESET, trigger(), self.reset_timeout_s)
        if name == "/sslrl/home":
            home = load_safety_geometry().home_m()
            self.arm.move_to(home * 1000.0)
            return True, f"arm at home {home.round(3).tolist()} m"
        raise ValueError(f"unknown view service {name}")

    def shutdown(self) -> None:
        self.gate.stop()
        self.encoder.stop()
        self.server.stop()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(ViewNode, args, threads=4))


if __name__ == "__main__":
    main()
