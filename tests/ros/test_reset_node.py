"""The reset node runs one routine at a time: a second /reset while one runs is refused at once, never queued
behind it or run beside it (a learner that timed out on its side retries while the first reset still moves)."""

from __future__ import annotations

import threading
import time

import pytest

from ros_nodes import contract
from tests.ros.helpers import Probe, start, stop, wait_for


@pytest.mark.slow
def test_a_reset_call_while_one_runs_is_refused_at_once():
    # No driver: the first call waits the routine's 10 s for the arm's services, which holds the routine busy.
    reset = start("-m", "ros_nodes.reset_node")
    probe = Probe("reset_probe")
    try:
        client = probe.node.create_client(contract.RESET.type, contract.RESET.name)
        wait_for(client.service_is_ready, 60, "the reset service")
        # Two calls at once: whichever the node takes first runs (and waits for the arm), the other is refused.
        done = threading.Semaphore(0)
        calls = [client.call_async(contract.RESET.type.Request()) for _ in range(2)]
        for call in calls:
            call.add_done_callback(lambda _f: done.release())
        t0 = time.monotonic()
        assert done.acquire(timeout=8.0), "neither reset was answered while the other ran"
        assert time.monotonic() - t0 < 8.0
        answered = [c for c in calls if c.done()]
        assert len(answered) == 1, [c.result().message for c in answered]
        refused = answered[0].result()
        assert not refused.success
        assert refused.message.startswith("reset refused: a reset is already running"), refused.message
        assert done.acquire(timeout=30.0), "the running reset never answered"
        running = next(c for c in calls if c is not answered[0]).result()
        assert not running.success and "did not appear" in running.message, running.message
    finally:
        probe.close()
        log = stop(reset)
    assert "busy 1" in log, log[-2000:]
