"""Calling a ROS service and waiting for its answer, one way for every caller.

The caller's node is spun by an executor in another thread (the node's own, or a reentrant group's other
threads), which completes the future; the caller only waits on it, with a timeout.
"""

from __future__ import annotations

import threading
from typing import Any


class ServiceUnavailable(TimeoutError):
    """The service did not appear within the wait."""


class ServiceTimeout(TimeoutError):
    """The service was there but did not answer within the timeout (the request is forgotten)."""


def call_service(client: Any, request: Any, timeout_s: float, wait_s: float | None = None) -> Any:
    """The response of ``client`` (an rclpy ``Client``) to ``request``. Waits up to ``wait_s`` (default:
    ``timeout_s``) for the service to appear, then up to ``timeout_s`` for the answer."""
    wait = timeout_s if wait_s is None else wait_s
    if not client.wait_for_service(timeout_sec=wait):
        raise ServiceUnavailable(f"{client.service_name} is not available (it did not appear in {wait:g} s)")
    future = client.call_async(request)
    done = threading.Event()
    future.add_done_callback(lambda _future: done.set())
    if not done.wait(timeout_s):
        client.remove_pending_request(future)  # a late answer must not complete a forgotten call
        raise ServiceTimeout(f"{client.service_name} did not answer in {timeout_s:g} s")
    return future.result()


def call_or_none(client: Any, request: Any, timeout_s: float, wait_s: float | None = None) -> Any | None:
    """``call_service``'s response, or None when the service did not appear or answer in time."""
    try:
        return call_service(client, request, timeout_s, wait_s)
    except TimeoutError:
        return None
