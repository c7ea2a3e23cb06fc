"""Watching is harmless and control is granted: the view (a real process) against the Foxglove protocol.

Viewers come and go by the hundred and the view survives; a foreign browser origin is refused at the handshake; the
operator's services exist only for the token's holder, and only a well-formed Trigger request reaches the arm (a
fake arm here: real rclpy services that count their calls); a taken port is one line and exit 2."""

from __future__ import annotations

import os
import re
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from websockets.exceptions import InvalidStatus

from ros_nodes import contract
from ros_nodes.images import to_msg
from sslrl.view import topics
from sslrl.view.client import FoxgloveClient
from sslrl.view.gate import trigger_request_error
from tests.ros.helpers import Probe, sslrl, start, stop, wait_for

TOKEN = "test-token-0123456789"
BAD_BODIES = {"binary junk": b"\x00\xff not json", "a JSON array": b"[]", "a JSON object with a field": b'{"a": 1}',
              "a 1 MB body": b"{" + b" " * 2**20 + b"}", "a JSON string": b'"{}"'}


def test_a_trigger_request_is_empty_or_an_empty_object():
    for ok in (b"", b"{}", b" { } ", b"\n"):
        assert trigger_request_error("json", ok) is None, ok
    for what, body in BAD_BODIES.items():
        assert trigger_request_error("json", body), what
    assert trigger_request_error("cbor", b"")


def test_beyond_loopback_the_view_is_read_only_unless_control_and_a_token():
    from sslrl.view.node import control_token

    assert len(control_token("127.0.0.1", False, None)) >= 16  # loopback: a fresh token, printed at start
    assert control_token("127.0.0.1", False, "given") == "given"
    assert control_token("0.0.0.0", False, "given") is None
    assert control_token("0.0.0.0", True, None) is None
    assert control_token("192.168.1.5", True, "given") == "given"


class FakeStack:
    """Tiny camera frames on every image topic the view may watch, and the arm's and learner's services, counted."""

    def __init__(self) -> None:
        self.probe = Probe("view_gate_probe")
        node = self.probe.node
        self.calls = {contract.ARM_ESTOP.name: 0, contract.LEARNER_PAUSE.name: 0}

        def serve(service):
            def answer(request, response):
                self.calls[service.name] += 1
                response.success, response.message = True, "fake"
                return response
            node.create_service(service.type, service.name, answer)

        serve(contract.ARM_ESTOP)
        serve(contract.LEARNER_PAUSE)
        feeds = [t for c in contract.CAMERAS for t in (contract.image_small(c), contract.image_raw(c))]
        self.publishers = [node.create_publisher(t.type, t.name, t.qos_pub)
                           for t in (*feeds, contract.TARGET_DEBUG, contract.CALIBRATION_DEBUG)]
        self.frame = np.random.default_rng(0).integers(0, 255, (8, 8, 3), dtype=np.uint8)
        self.running = True
        self.thread = threading.Thread(target=self._publish, daemon=True)
        self.thread.start()

    def _publish(self) -> None:
        while self.running:
            stamp = self.probe.node.get_clock().now().to_msg()
            for publisher in self.publishers:
                publisher.publish(to_msg(self.frame, stamp, "camera"))
            time.sleep(0.05)

    def close(self) -> None:
        self.running = False
        self.thread.join(timeout=5)
        self.probe.close()


@pytest.fixture(scope="module")
def view():
    """The view alone (no driver): its process, its URL and the fake stack around it."""
    os.environ["SSLRL_VIEW_TOKEN"] = TOKEN
    try:
        proc = start("-m", "sslrl.view.node", "--ros-args", "-p", "port:=0", "-p", "image_rate_hz:=50.0",
                     "-p", "scene_rate_hz:=50.0", "-p", "niceness:=0")
    finally:
        del os.environ["SSLRL_VIEW_TOKEN"]
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(proc.stdout), daemon=True).start()
    fake = FakeStack()
    try:
        def port():
            assert proc.poll() is None, "".join(lines)
            return next((int(m.group(1)) for line in lines for m in [re.search(r"listening on ws://[\d.]+:(\d+)", line)]
                         if m), None)

        url = f"ws://127.0.0.1:{wait_for(port, 120, 'the view to listen')}"
        yield proc, url, fake, lines
    finally:
        fake.close()
        out = stop(proc)
        log = "".join(lines) + out
        (Path(os.environ.get("VIEW_LOG", "/dev/null"))).write_text(log)
        assert "Traceback" not in log, log[-4000:]


def _watch_everything(url: str, image: bool = False) -> None:
    """Connect, subscribe to every channel (the view subscribes its ROS image topics), receive, close."""
    client = FoxgloveClient(url)
    try:
        client.wait(lambda: len(client.channels) >= len(topics.IMAGE_TOPICS) + 13, 30, "every channel")
        for topic in list(client.channels):
            client.subscribe(topic)
        watched = topics.IMAGE_TOPICS if image else list(client.channels)
        client.wait(lambda: any(client.messages[t] for t in watched), 30, "an image" if image else "a message")
    finally:
        client.close()


def test_viewers_coming_and_going_never_end_the_view(view):
    proc, url, _, lines = view
    for cycle in range(200):
        _watch_everything(url, image=cycle % 20 == 0)  # an image now and then: the ROS side really streams
    errors: list[BaseException] = []

    def watch():
        try:
            _watch_everything(url)
        except BaseException as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    crowd = [threading.Thread(target=watch) for _ in range(20)]
    for thread in crowd:
        thread.start()
    for thread in crowd:
        thread.join(timeout=120)
    assert not errors, errors[:3]
    assert proc.poll() is None, "".join(lines)[-3000:]
    _watch_everything(url, image=True)  # and it still serves


def test_a_foreign_origin_is_refused_at_the_handshake(view):
    _, url, _, lines = view
    for origin in ("http://evil.example", "null", "http://127.0.0.1:8000"):
        with pytest.raises(InvalidStatus, match="403"):
            FoxgloveClient(url, origin=origin, open_timeout=10)
    client = FoxgloveClient(f"{url}/?token={TOKEN}", origin="https://app.foxglove.dev")
    client.close()
    wait_for(lambda: any("refused a connection" in line and "evil.example" in line for line in lines), 10,
             "the refusal in the view's log")


def test_control_needs_the_token_and_a_well_formed_request(view):
    _, url, fake, lines = view
    for address in (url, f"{url}/?token=wrong"):
        reader = FoxgloveClient(address)
        try:
            reader.wait(lambda r=reader: r.server_info and r.channels, 20, "the view's channels")
            time.sleep(0.3)
            assert reader.services == {} and "services" not in reader.server_info["capabilities"]
            for service_id in range(1, len(topics.SERVICES) + 1):  # calling the ids blindly: refused, not run
                with pytest.raises(RuntimeError, match="token"):
                    reader.call("", service_id=service_id, timeout=10)
        finally:
            reader.close()
    assert fake.calls == {contract.ARM_ESTOP.name: 0, contract.LEARNER_PAUSE.name: 0}

    operator = FoxgloveClient(f"{url}/?token={TOKEN}")
    try:
        assert set(operator.wait(lambda: len(operator.services) == len(topics.SERVICES) and operator.services, 20,
                                 "the operator's services")) == set(topics.SERVICES)
        for body in BAD_BODIES.values():
            with pytest.raises(RuntimeError, match="Trigger request"):
                operator.call("/sslrl/estop", body=body, timeout=10)
        assert fake.calls == {contract.ARM_ESTOP.name: 0, contract.LEARNER_PAUSE.name: 0}, "a bad body was run"
        for body in (b"", b"{}"):
            answer = operator.call("/sslrl/estop", body=body, timeout=30)
            assert answer["success"], answer
        assert fake.calls == {contract.ARM_ESTOP.name: 2, contract.LEARNER_PAUSE.name: 2}
    finally:
        operator.close()
    logged = [line for line in lines if "operator /sslrl/estop from client" in line]
    assert len(logged) == 2 and all(re.search(r"at 127\.0\.0\.1:\d+", line) for line in logged), logged
    assert sum("REFUSED" in line for line in lines) >= 2 * len(topics.SERVICES) + len(BAD_BODIES)


def test_a_taken_port_is_one_line_and_exit_2():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        out = sslrl("view", "--port", str(taken.getsockname()[1]), timeout=120)
    assert out.returncode == 2, out.stdout + out.stderr
    errors = [line for line in out.stderr.splitlines() if line.strip()]
    # The gate's refusal, at bind: the SDK's server (30 s of retries, then a traceback) never tries that port.
    assert len(errors) == 1 and "cannot serve the view" in errors[0] and "Traceback" not in out.stderr, out.stderr
