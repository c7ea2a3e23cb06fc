"""The twin-serial stack (the twin's cameras and its serial emulator on a pty, the REAL driver node on that pty, the
target, calibration and reset nodes) with the real learner node: the arm's line goes silent in the middle of an
episode (the emulator's process is frozen with SIGSTOP, so no reply comes back: the driver reports a link fault),
the learner latches the arm's stop and says so, and after the line is back and `sslrl resume` it finishes its
steps with exactly that many stored transitions.

On this stack the driver latches first (its stop of the silent move is not confirmed by the arm, a latch of its
own), so the learner's next step is refused and its frames time out: a transient fault, and the reset then waits
on the latch. The learner's own hold for a link or power fault is tested on the driver alone
(test_learner_hold.py)."""

from __future__ import annotations

import os
import signal

import pytest

from ros_nodes import contract
from sslrl_core.checkpoint import load_checkpoint
from sslrl_core.logger import read_jsonl
from tests.ros.helpers import Probe, sslrl, start, stop, wait_for
from tests.ros.test_twin_stack import _last_json


@pytest.mark.slow
def test_a_silent_arm_line_latches_the_arm_and_the_learner_finishes_after_resume(tmp_path):
    link, run = tmp_path / "uarm", tmp_path / "run"
    twin = start("-m", "ros_nodes.twin_serial_node", "--ros-args", "-p", f"serial_link:={link}",
                 "-p", "small_size:=48")
    wait_for(link.exists, 60, "the emulated port")
    driver = start("-m", "ros_nodes.driver_node", "--ros-args", "-p", f"port:={link}", "-p", "command_timeout_s:=0.5",
                   "-p", "move_timeout_s:=3.0", "-p", "speed_m_per_s:=0.15")
    support = start("-m", "sslrl", "up", "twin", "--only", "target,calibration,reset", "--quiet",
                    "--log-dir", str(tmp_path / "logs"))
    probe = Probe()
    learner, frozen = None, False
    try:
        states, moves, latches = [], [], []
        probe.node.create_subscription(contract.LEARNER_STATUS.type, contract.LEARNER_STATUS.name,
                                       lambda m: states.append({kv.key: kv.value for kv in m.values} | {
                                           "message": m.message}), contract.LEARNER_STATUS.qos_sub)
        probe.node.create_subscription(contract.MOVE.type, contract.MOVE.name, moves.append, contract.MOVE.qos_sub)
        probe.node.create_subscription(contract.LATCH.type, contract.LATCH.name, latches.append,
                                       contract.LATCH.qos_sub)
        learner = start("-m", "ros_nodes.learner_node", "--ros-args", "-p", f"out:={run}", "-p", "steps:=40",
                        "-p", "seed_steps:=30", "-p", "batch_size:=8", "-p", "hidden_dim:=32",
                        "-p", "episode_steps:=20", "-p", "eval_every:=0", "-p", "eval_episodes:=1",
                        "-p", "checkpoint_every:=20", "-p", "image_size:=48", "-p", "crop_size:=40",
                        "-p", "step_timeout_s:=4.0", "-p", "fault_backoff_s:=0.5")
        wait_for(lambda: len(moves) >= 5, 240, "five moves of the first episode")
        os.kill(twin.pid, signal.SIGSTOP)  # the arm's line goes silent
        frozen = True
        try:
            held = wait_for(lambda: states and states[-1]["state"] == "latched" and states[-1], 120,
                            "the learner to latch the arm")
        except AssertionError as exc:
            raise AssertionError(f"{exc}; status {states[-5:]}; learner said:\n{stop(learner)[-3000:]}") from None
        # Either the learner held the arm for the move's link fault, or the driver had latched already (its stop
        # of the silent move was not confirmed by the arm): held both ways, and the operator is told the same.
        assert ("link fault" in held["message"] or "not confirmed by the arm" in held["message"]) and \
            "`sslrl resume`" in held["action"], held
        assert latches[-1].level == latches[-1].ERROR
        os.kill(twin.pid, signal.SIGCONT)  # the line is back: the operator resumes
        frozen = False
        resumed = sslrl("resume", timeout=120)
        assert resumed.returncode == 0, resumed.stdout + resumed.stderr
        out = learner.communicate(timeout=300)[0]
        assert learner.returncode == 0, out[-3000:]
        summary = _last_json(out)
        assert summary["env_steps"] == 40 and "latched" in summary["status_changes"], summary
        assert summary["status_changes"][-1] == "finished"
        counters = load_checkpoint(run)["counters"]
        assert counters["env_steps"] == 40 and counters["replay_transitions"] == 40
        faults = read_jsonl(run / "faults.jsonl")
        assert faults and faults[0]["where"] == "step", faults
        episodes = read_jsonl(run / "train.jsonl")
        assert episodes[0]["cut_by_fault"], episodes
    finally:
        if frozen:
            os.kill(twin.pid, signal.SIGCONT)
        if learner is not None and learner.poll() is None:
            stop(learner)
        probe.close()
        stop(support)
        stop(driver)
        stop(twin)
