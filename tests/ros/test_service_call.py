"""``ros_nodes.service_call``: one way to call a service and wait, against real rclpy nodes in this process."""

from __future__ import annotations

import threading
import time

import pytest
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from std_srvs.srv import Trigger

from ros_nodes.service_call import ServiceTimeout, ServiceUnavailable, call_or_none, call_service


@pytest.fixture()
def served(context):
    """A server with an answering and a silent (answers only when released) Trigger service, and a client node,
    spun by one executor in a thread."""
    release = threading.Event()

    def answer(request, response):
        response.success, response.message = True, "done"
        return response

    def silent(request, response):
        release.wait(5.0)
        response.success, response.message = True, "late"
        return response

    server = Node("service_call_server", context=context)
    server.create_service(Trigger, "/service_call/answer", answer)
    server.create_service(Trigger, "/service_call/silent", silent)
    caller = Node("service_call_client", context=context)
    executor = MultiThreadedExecutor(num_threads=3, context=context)
    executor.add_node(server)
    executor.add_node(caller)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    yield caller
    release.set()
    executor.shutdown(timeout_sec=2.0)
    spinner.join(timeout=2.0)
    server.destroy_node()
    caller.destroy_node()


def test_a_call_returns_the_response_and_says_which_service_failed_how(served) -> None:
    answer = served.create_client(Trigger, "/service_call/answer")
    assert call_service(answer, Trigger.Request(), 5.0).message == "done"
    silent = served.create_client(Trigger, "/service_call/silent")
    started = time.monotonic()
    with pytest.raises(ServiceTimeout, match=r"^/service_call/silent did not answer in 0.3 s$"):
        call_service(silent, Trigger.Request(), 0.3)
    assert time.monotonic() - started < 2.0  # the call ended at its timeout, not at the late answer
    absent = served.create_client(Trigger, "/service_call/absent")
    with pytest.raises(ServiceUnavailable, match=r"^/service_call/absent is not available"):
        call_service(absent, Trigger.Request(), 5.0, wait_s=0.2)
    assert call_or_none(absent, Trigger.Request(), 0.2) is None and call_or_none(silent, Trigger.Request(), 0.2) is None
    assert isinstance(ServiceTimeout("x"), TimeoutError) and isinstance(ServiceUnavailable("x"), TimeoutError)
