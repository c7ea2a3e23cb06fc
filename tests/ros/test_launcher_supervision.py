"""The launcher's supervision with stand-in nodes (``tests.ros.fake_node``, plain processes): a node that only
watches dies and comes back while the stack runs on; one that cannot run is left out; a critical node's death stops
the stack through the learner, which is asked to stop first (SIGTERM: the stack ended by itself)."""

from __future__ import annotations

import threading
import time

from ros_nodes.launcher import NodeSpec, Stack
from tests.ros.helpers import wait_for

FAKE = "tests.ros.fake_node"


def _stack(tmp_path, **behaviour) -> tuple[Stack, object]:
    record = tmp_path / "events.txt"
    record.touch()
    specs = [NodeSpec(name, FAKE, main=name == "learner", critical=name != "view",
                      parameters={"record": str(record), **params}) for name, params in behaviour.items()]
    return Stack(specs, tmp_path / "logs", echo=False, estop=False), record


def _events(record) -> list[tuple[str, str, float]]:
    return [(line.split()[0], line.split()[1], float(line.split()[-1])) for line in record.read_text().splitlines()]


def test_a_watcher_killed_is_restarted_and_the_other_nodes_never_notice(tmp_path):
    stack, record = _stack(tmp_path, arm={}, view={}, learner={"exit_after_s": 4.0})
    killed: list[float] = []

    def kill_the_view() -> None:
        wait_for(lambda: any(e[:2] == ("view", "started") for e in _events(record)), 20, "the view")
        killed.append(time.monotonic())
        stack.processes["view"].kill()  # kill -9

    threading.Thread(target=kill_the_view, daemon=True).start()
    assert stack.run() == 0
    events = _events(record)
    starts = [t for name, what, t in events if (name, what) == ("view", "started")]
    assert len(starts) == 2 and starts[1] - killed[0] < 5.0, events
    assert stack.restarts == {"view": 1}
    assert [what for name, what, _ in events if name == "arm"] == ["started", "SIGTERM", "exited"], events
    assert "restarted" in (tmp_path / "logs" / "view.log").read_text()


def test_a_watcher_that_cannot_run_is_left_out_and_the_stack_runs_on(tmp_path, capfd):
    stack, record = _stack(tmp_path, arm={}, view={"exit_after_s": 0.1, "exit_code": 2},
                           learner={"exit_after_s": 2.0})
    assert stack.run() == 0
    err = capfd.readouterr().err
    assert "node 'view' cannot run (error: port 8765 is taken); the stack runs on without it" in err, err
    assert stack.restarts == {} and [e[1] for e in _events(record) if e[0] == "view"] == ["started", "exited"]


def test_a_critical_death_stops_the_learner_first_then_the_rest(tmp_path, capfd):
    stack, record = _stack(tmp_path, arm={"exit_after_s": 1.0, "exit_code": 1}, camera={},
                           learner={"stop_s": 1.0})
    assert stack.run() == 1
    assert "node 'arm' died with exit code 1; stopping the stack through the learner's checkpoint" in \
        capfd.readouterr().err
    at = {(name, what): t for name, what, t in _events(record)}
    assert at[("learner", "SIGTERM")] < at[("learner", "exited")] <= at[("camera", "SIGTERM")], at


def test_a_node_that_overruns_its_stop_grace_is_killed_and_said_so(tmp_path, capfd, monkeypatch):
    import ros_nodes.launcher as launcher

    monkeypatch.setattr(launcher, "STOP_GRACE_S", 1.0)  # the support nodes' grace (10 s in a real stack)
    stack, record = _stack(tmp_path, arm={"stop_s": 30.0}, learner={"exit_after_s": 1.0})
    started = time.monotonic()
    assert stack.run() == 0
    assert time.monotonic() - started < 20.0  # killed at the grace, not after its 30 s stop
    err = capfd.readouterr().err
    assert "sslrl up: arm did not stop within 1 s of SIGTERM: killed (SIGKILL); its log: " in err, err
    assert [e[1] for e in _events(record) if e[0] == "arm"] == ["started", "SIGTERM"]  # never its "exited"
