"""The reset node runs one routine at a time and never one twice for a retry: a second /reset while one runs joins
it (answered with its outcome), a third at once is refused; and the learner's reset survives a lost reply or a
lost request (a link cut between the hosts) in about reset_reply_s, not reset_timeout_s. Real rclpy nodes, the
reset node's routine replaced by a short stand-in (the routine itself runs in test_twin_stack.py)."""

from __future__ import annotations

import threading
import time

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor

from ros_nodes import contract
from ros_nodes.reset_call import ResetCaller
from ros_nodes.reset_node import ResetNode
from tests.ros.helpers import Probe, wait_for

ROUTINE_S = 0.6
REPLY_S = 1.0


class ScriptedReset(ResetNode):
    """The reset node, its routine a short sleep; ``withhold``: what happens to the first call (``"reply"``: the
    reset runs but its reply never comes; ``"request"``: the call never reaches the reset, as if lost)."""

    def __init__(self, withhold: str | None, **kwargs) -> None:
        super().__init__(**kwargs)
        self.withhold = withhold
        self.routines = 0
        self.release = threading.Event()  # ends a withheld call at teardown

    def _reset(self, response):
        self.routines += 1
        time.sleep(ROUTINE_S)
        response.success, response.message = True, f"stand-in reset {self.routines} done"
        return response

    def _on_reset(self, request, response):
        first, self.withhold = self.withhold, None
        if first == "request":
            self.release.wait()
            return response
        answered = super()._on_reset(request, response)
        if first == "reply":
            self.release.wait()
        return answered


@pytest.fixture
def reset_node():
    nodes = []

    def make(withhold):
        context = Context()
        rclpy.init(context=context)
        node = ScriptedReset(withhold, context=context)
        executor = MultiThreadedExecutor(num_threads=4, context=context)
        executor.add_node(node)
        thread = threading.Thread(target=executor.spin, daemon=True)
        thread.start()
        nodes.append((node, executor, thread, context))
        return node

    yield make
    for node, executor, thread, context in nodes:
        node.release.set()
        executor.shutdown()
        thread.join(timeout=5)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


@pytest.mark.parametrize("withhold", [None, "reply", "request"])
def test_a_lost_reset_reply_or_request_is_recovered_in_about_reset_reply_s(reset_node, withhold):
    node = reset_node(withhold)
    probe = Probe(f"reset_caller_{withhold}")
    warnings: list[str] = []
    try:
        caller = ResetCaller(probe.node, REPLY_S, warn=warnings.append)
        wait_for(lambda: caller._outcome is not None, 20, "the reset node's latched outcome")
        t0 = time.monotonic()
        success, message = caller.call(timeout_s=30.0, wait_s=10.0)
        elapsed = time.monotonic() - t0
    finally:
        probe.close()
    assert success and message == "stand-in reset 1 done", message
    assert node.routines == 1, "a retry ran the reset a second time"
    if withhold is None:  # the reply, never the outcome (which is published just before it)
        assert (caller.recovered, caller.retries, warnings) == (0, 0, []), warnings
        assert elapsed < ROUTINE_S + 1.0, elapsed
        return
    if withhold == "reply":  # the outcome answers at the first look after the reset ended: no new call
        assert (caller.recovered, caller.retries) == (1, 0), warnings
        assert REPLY_S <= elapsed < REPLY_S + ROUTINE_S + 1.5, elapsed
    else:  # no reset started: called again after reply_s, the second call runs the one reset
        assert (caller.recovered, caller.retries) == (0, 1), warnings
        assert REPLY_S <= elapsed < 2 * REPLY_S + ROUTINE_S + 1.0, elapsed
    assert "lost" in warnings[0], warnings


def test_a_call_while_a_reset_runs_joins_it_and_a_third_is_refused(reset_node):
    node = reset_node(None)
    probe = Probe("reset_joiner")
    try:
        client = probe.node.create_client(contract.RESET.type, contract.RESET.name)
        wait_for(client.service_is_ready, 20, "the reset service")
        request = client.srv_type.Request()
        first = client.call_async(request)
        wait_for(lambda: node._run is not None, 5, "the first reset to start")
        joined, refused = client.call_async(request), None
        wait_for(lambda: node._joined == 1, 5, "the second call to join")
        refused = client.call_async(request)
        for future in (first, joined, refused):
            wait_for(future.done, 10, "every call's answer")
    finally:
        probe.close()
    assert node.routines == 1
    assert first.result().success and joined.result().message == first.result().message
    assert not refused.result().success and refused.result().message.startswith("reset refused"), \
        refused.result().message
    assert node.counts["joined"] == 1 and node.counts["busy"] == 1
