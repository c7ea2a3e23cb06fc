"""The gate in front of the view's foxglove-sdk WebSocket server: who may watch, and who may drive.

foxglove-sdk's Python server (0.30) has no hook for the handshake's ``Origin`` nor for the client's address, so the
view's public port is this gate (the ``websockets`` library), and the SDK server listens on a loopback port of its
own and carries only data (no services). The gate

- refuses a handshake whose ``Origin`` is not on the allow-list (HTTP 403): no Origin (native clients, such as
  ``foxglove_bridge`` tools and the tests' client) and the Foxglove app's own origins pass; a page elsewhere in the
  operator's browser (cross-site WebSocket hijacking) does not;
- relays every message between the client and the SDK server unchanged, except the operator's services: the gate
  advertises them, and answers their calls itself, only to a connection that presented the control token
  (``ws://host:port/?token=...``, as Jupyter's server does); to any other connection they do not exist;
- accepts a Trigger request only as an empty body or ``{}`` (anything else: a failure, nothing done);
- logs every connection and every call with the client's id and address (the view logs the calls it runs).
"""

from __future__ import annotations

import asyncio
import hmac
import itertools
import json
import struct
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from urllib.parse import parse_qs, urlsplit

from websockets.asyncio.client import connect
from websockets.asyncio.server import serve
from websockets.exceptions import ConnectionClosed

FOXGLOVE_ORIGINS = ("https://app.foxglove.dev", "https://studio.foxglove.dev")
SUBPROTOCOLS = ["foxglove.sdk.v1"]  # what the SDK server speaks (it refuses foxglove.websocket.v1 alone)
SERVICE_CALL_REQUEST = 0x02   # client -> server, binary: op, service id, call id, encoding length, encoding, body
SERVICE_CALL_RESPONSE = 0x03  # server -> client, binary: the same layout
MAX_TRIGGER_BODY = 64         # bytes: "{}" with some whitespace; a Trigger request has no fields
MAX_MESSAGE = 2 ** 21         # a client sends subscriptions and calls; a larger message closes the connection
# A departing viewer's upstream link is closed without waiting long for the SDK server's close frame: the relay
# no longer reads it, so the frame may sit behind a full queue of images.
UPSTREAM_CLOSE_S = 0.5


def trigger_request_error(encoding: str, body: bytes) -> str | None:
    """Why ``body`` is not a valid std_srvs/Trigger request (empty, or the JSON object ``{}``), or None."""
    if encoding != "json":
        return f"the request encoding must be json, not {encoding[:32]!r}"
    if len(body) > MAX_TRIGGER_BODY:
        return f"a Trigger request has no fields: {{}} or nothing, not {len(body)} bytes"
    if not body.strip():
        return None
    try:
        value = json.loads(body)
    except (UnicodeDecodeError, ValueError):
        return "the request body is not JSON: a Trigger request is {} or nothing"
    if value != {}:
        return f"a Trigger request has no fields: {{}} or nothing, not {type(value).__name__} {body[:32]!r}"
    return None


@dataclass(frozen=True)
class Peer:
    """One connection through the gate."""

    id: int
    address: str
    origin: str | None
    control: bool

    def __str__(self) -> str:
        return f"client {self.id} at {self.address} (origin {self.origin or 'none'})"


@dataclass(frozen=True)
class GateService:
    """An operator service: its advertisement (the ws-protocol service object, without id) and its handler
    ``handle(peer) -> (ok, message)``, which may block (it runs on a worker thread, never on the relay)."""

    name: str
    advertisement: dict
    handle: Callable[[Peer], tuple[bool, str]]


class ViewGate:
    def __init__(self, host: str, port: int, upstream_port: int, services: list[GateService],
                 allowed_origins: list[str], token: str | None, logger) -> None:
        self.host, self.port, self.upstream_port = host, port, upstream_port
        self.services = {i: s for i, s in enumerate(services, start=1)}
        self.allowed_origins = [None, *allowed_origins]  # None: no Origin header (a native client)
        self.token = token  # None: read-only for everyone
        self.logger = logger  # .info / .warning (an rclpy logger)
        self.peers: dict[int, Peer] = {}
        self.refused_origins = 0
        self._ids = itertools.count(1)
        self._workers = ThreadPoolExecutor(max_workers=4, thread_name_prefix="view-call")
        self._loop = asyncio.new_event_loop()
        self._server = None
        self._calls: set[asyncio.Task] = set()
        self._thread = threading.Thread(target=self._loop.run_forever, name="view-gate", daemon=True)

    def start(self) -> int:
        """Bind and serve; the bound port. A taken port raises OSError here, at once."""
        async def bind():
            return await serve(self._handle, self.host, self.port, origins=self.allowed_origins,
                               subprotocols=SUBPROTOCOLS, process_request=self._check_origin, compression=None,
                               max_size=MAX_MESSAGE)

        self._thread.start()
        self._server = asyncio.run_coroutine_threadsafe(bind(), self._loop).result()
        return self._server.sockets[0].getsockname()[1]

    def stop(self, timeout_s: float = 5.0) -> None:
        if self._server is not None:
            self._server.close()
            try:
                asyncio.run_coroutine_threadsafe(self._server.wait_closed(), self._loop).result(timeout=timeout_s)
            except TimeoutError:  # the process is ending anyway: say so rather than wait on
                self.logger.warning(f"view gate: {len(self.peers)} connection(s) still closing after {timeout_s:g} s")
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=5.0)
        self._workers.shutdown(wait=False, cancel_futures=True)

    def _check_origin(self, connection, request):
        origin = request.headers.get("Origin")
        if origin not in self.allowed_origins:  # websockets answers 403 after this; say who was refused
            self.refused_origins += 1
            host, port = connection.remote_address[:2]
            self.logger.warning(f"view gate: refused a connection from {host}:{port} with Origin {origin!r} "
                                "(not allowed; allow it with --allow-origin)")
        return None

    def _grants_control(self, path: str) -> bool:
        if self.token is None:
            return False
        given = parse_qs(urlsplit(path).query).get("token", [""])[0]
        return hmac.compare_digest(given.encode(), self.token.encode())

    async def _handle(self, client) -> None:
        host, port = client.remote_address[:2]
        peer = Peer(next(self._ids), f"{host}:{port}", client.request.headers.get("Origin"),
                    self._grants_control(client.request.path))
        self.peers[peer.id] = peer
        self.logger.info(f"view gate: {peer} connected, {'control' if peer.control else 'read-only'}")
        try:
            async with connect(f"ws://127.0.0.1:{self.upstream_port}", subprotocols=[client.subprotocol],
                               compression=None, max_size=None, open_timeout=10,
                               close_timeout=UPSTREAM_CLOSE_S) as server:
                relays = [asyncio.create_task(self._to_server(peer, client, server)),
                          asyncio.create_task(self._to_client(peer, server, client))]
                done, pending = await asyncio.wait(relays, return_when=asyncio.FIRST_COMPLETED)
                for task in pending:
                    task.cancel()
                await asyncio.gather(*pending, return_exceptions=True)
                for task in done:  # the side that ended first: closed (expected), or a bug (raised here)
                    if isinstance(task.exception(), ConnectionClosed):
                        continue
                    task.result()
        except (OSError, ConnectionClosed, TimeoutError):
            pass
        finally:
            self.peers.pop(peer.id, None)
            self.logger.info(f"view gate: {peer} left")

    async def _to_server(self, peer: Peer, client, server) -> None:
        async for message in client:
            if isinstance(message, str):
                await server.send(message)
            elif message[:1] == bytes([SERVICE_CALL_REQUEST]):  # its own task: an e-stop never waits for a reset
                call = asyncio.create_task(self._call(peer, client, message))
                self._calls.add(call)
                call.add_done_callback(self._calls.discard)
            # any other binary message (client publishing, playback control) is a capability the view lacks

    async def _to_client(self, peer: Peer, server, client) -> None:
        async for message in server:
            info = json.loads(message) if peer.control and isinstance(message, str) and \
                '"serverInfo"' in message[:64] else None
            if info is not None and info.get("op") == "serverInfo":
                info["capabilities"] = [*info.get("capabilities", []), "services"]
                await client.send(json.dumps(info))
                await client.send(json.dumps({"op": "advertiseServices", "services": [
                    {"id": i, "name": s.name, **s.advertisement} for i, s in self.services.items()]}))
                continue
            await client.send(message)

    async def _call(self, peer: Peer, client, message: bytes) -> None:
        if len(message) < 13:
            return  # not a service call request: nothing to answer
        _, service_id, call_id, encoding_length = struct.unpack_from("<BIII", message)
        encoding = message[13:13 + encoding_length].decode(errors="replace")
        body = message[13 + encoding_length:]
        service = self.services.get(service_id)
        name = service.name if service else f"service id {service_id}"
        if not peer.control or service is None:
            reason = "no such service" if peer.control else "control needs the view's token (ws://...?token=...)"
            self.logger.warning(f"view gate: REFUSED {name} from {peer}: {reason}")
            await self._fail(client, service_id, call_id, reason)
            return
        error = trigger_request_error(encoding, body)
        if error is not None:
            self.logger.warning(f"view gate: REFUSED {name} from {peer}: {error}")
            await self._fail(client, service_id, call_id, error)
            return
        try:
            ok, text = await self._loop.run_in_executor(self._workers, service.handle, peer)
        except Exception as exc:  # say what failed; the view stays up
            ok, text = False, f"{type(exc).__name__}: {exc}"
        response = json.dumps({"success": ok, "message": text}).encode()
        try:
            await client.send(struct.pack("<BIII", SERVICE_CALL_RESPONSE, service_id, call_id, 4) + b"json"
                              + response)
        except ConnectionClosed:
            pass

    async def _fail(self, client, service_id: int, call_id: int, reason: str) -> None:
        await client.send(json.dumps({"op": "serviceCallFailure", "serviceId": service_id, "callId": call_id,
                                      "message": reason}))
