"""A minimal client of the Foxglove WebSocket protocol (what the Foxglove app speaks), for tests, the benchmark and
the README's composed screenshot:
channel advertisements, subscriptions, binary message data (protobuf decoded with the advertised schema) and
service calls."""

from __future__ import annotations

import base64
import json
import struct
import threading
import time
from collections import defaultdict

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from websockets.sync.client import connect

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]
MESSAGE_DATA, SERVICE_CALL_REQUEST, SERVICE_CALL_RESPONSE = 0x01, 0x02, 0x03


class FoxgloveClient:
    def __init__(self, url: str, open_timeout: float = 20.0, origin: str | None = None) -> None:
        """``url`` with ``?token=...`` for the operator's services; ``origin``: the Origin header a browser sends
        (None: none, as a native client)."""
        self.ws = connect(url, subprotocols=SUBPROTOCOLS, open_timeout=open_timeout, max_size=None, origin=origin)
        self.subprotocol = self.ws.subprotocol
        self.channels: dict[str, dict] = {}    # topic -> advertised channel
        self.services: dict[str, dict] = {}    # name -> advertised service
        self.messages: dict[str, list] = defaultdict(list)  # topic -> [(log_time_ns, payload bytes)]
        self.responses: dict[int, tuple[str, bytes]] = {}
        self.failures: dict[int, str] = {}
        self.server_info: dict = {}
        self._subscriptions: dict[int, str] = {}
        self._cond = threading.Condition()
        self._classes: dict[str, type] = {}
        self._closed = False
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        try:
            for frame in self.ws:
                with self._cond:
                    if isinstance(frame, str):
                        self._on_text(json.loads(frame))
                    elif frame[0] == MESSAGE_DATA:
                        sub_id, log_time = struct.unpack_from("<IQ", frame, 1)
                        topic = self._subscriptions.get(sub_id)
                        if topic is not None:
                            self.messages[topic].append((log_time, bytes(frame[13:])))
                    elif frame[0] == SERVICE_CALL_RESPONSE:
                        _service, call_id, enc_len = struct.unpack_from("<III", frame, 1)
                        encoding = frame[13:13 + enc_len].decode()
                        self.responses[call_id] = (encoding, bytes(frame[13 + enc_len:]))
                    self._cond.notify_all()
        except Exception:  # connection closed
            pass
        finally:
            with self._cond:
                self._closed = True
                self._cond.notify_all()

    def _on_text(self, msg: dict) -> None:
        op = msg.get("op")
        if op == "serverInfo":
            self.server_info = msg
        elif op == "advertise":
            for channel in msg["channels"]:
                self.channels[channel["topic"]] = channel
        elif op == "advertiseServices":
            for service in msg["services"]:
                self.services[service["name"]] = service
        elif op == "serviceCallFailure":
            self.failures[msg["callId"]] = msg.get("message", "")

    def wait(self, predicate, timeout: float, what: str):
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                value = predicate()
                if value:
                    return value
                remaining = deadline - time.monotonic()
                if remaining <= 0 or self._closed:
                    raise AssertionError(f"timed out after {timeout} s waiting for {what}")
                self._cond.wait(min(remaining, 0.5))

    def subscribe(self, topic: str, timeout: float = 20.0) -> None:
        channel = self.wait(lambda: self.channels.get(topic), timeout, f"channel {topic} to be advertised")
        sub_id = len(self._subscriptions) + 1
        with self._cond:
            self._subscriptions[sub_id] = topic
        self.ws.send(json.dumps({"op": "subscribe", "subscriptions": [{"id": sub_id, "channelId": channel["id"]}]}))

    def unsubscribe_all(self) -> None:
        with self._cond:
            ids, self._subscriptions = list(self._subscriptions), {}
        if ids:
            self.ws.send(json.dumps({"op": "unsubscribe", "subscriptionIds": ids}))

    def wait_messages(self, topic: str, count: int, timeout: float) -> list:
        return self.wait(lambda: self.messages[topic][-count:] if len(self.messages[topic]) >= count else None,
                         timeout, f"{count} message(s) on {topic}")

    def decode(self, topic: str, payload: bytes):
        """A protobuf message (decoded with the channel's advertised schema) or a JSON object."""
        channel = self.channels[topic]
        if channel["encoding"] == "json":
            return json.loads(payload)
        name = channel["schemaName"]
        if name not in self._classes:
            files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
            pool = descriptor_pool.DescriptorPool()
            for file in files.file:
                pool.Add(file)
            self._classes[name] = message_factory.GetMessageClass(pool.FindMessageTypeByName(name))
        return self._classes[name].FromString(payload)

    def call(self, service: str, request: dict | None = None, timeout: float = 30.0, body: bytes | None = None,
             service_id: int | None = None) -> dict:
        """Call an advertised service with ``request`` (JSON) or the raw ``body``; ``service_id`` calls an id
        whether or not it was advertised to this client."""
        if service_id is None:
            service_id = self.wait(lambda: self.services.get(service), 20.0,
                                   f"service {service} to be advertised")["id"]
        call_id = int(time.monotonic_ns() % 2**31)
        encoding = b"json"
        payload = json.dumps(request or {}).encode() if body is None else body
        self.ws.send(struct.pack("<BIII", SERVICE_CALL_REQUEST, service_id, call_id, len(encoding)) + encoding
                     + payload)
        self.wait(lambda: call_id in self.responses or call_id in self.failures, timeout, f"the answer of {service}")
        if call_id in self.failures:
            raise RuntimeError(f"{service} failed: {self.failures[call_id]}")
        return json.loads(self.responses[call_id][1])

    def close(self) -> None:
        self.ws.close()
        self._reader.join(timeout=5.0)
