"""The ROS 2 stack on the twin, every node its own process (real rclpy, Fast DDS on localhost)."""

from __future__ import annotations

import json
import re
import subprocess

import numpy as np
import pytest
from geometry_msgs.msg import Vector3Stamped

from ros_nodes import contract
from sslrl_core.checkpoint import load_checkpoint
from sslrl_core.logger import read_jsonl
from tests.ros.helpers import FAST_STACK, Probe, sslrl, start, stop, wait_for


def _last_json(text: str) -> dict:
    for line in reversed(text.strip().splitlines()):
        line = line.split("] ", 1)[-1]
        if line.startswith("{"):
            return json.loads(line)
    raise AssertionError(f"no JSON summary in output:\n{text[-3000:]}")


@pytest.mark.slow
def test_twin_stack_calibrates_and_trains_two_episodes_with_resets(tmp_path):
    run = tmp_path / "run"
    proc = sslrl("up", "twin", "--calibrate", "--log-dir", str(tmp_path / "logs"),
                 "--set", f"calibration.directory={tmp_path}", "--set", f"learner.out={run}",
                 "--set", "learner.steps=40", *FAST_STACK, timeout=400)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "calibration done" in proc.stderr
    assert (tmp_path / "twin_top.yaml").exists()
    summary = _last_json(proc.stdout)
    assert summary["env_steps"] == 40 and summary["episodes"] == 2
    assert summary["env_stats"]["steps"] == 40 + 20  # two training episodes and one evaluation episode
    episodes = read_jsonl(run / "train.jsonl")
    assert [e["episode_length"] for e in episodes] == [20, 20]
    assert all(np.isfinite(e["episode_return"]) for e in episodes)
    assert read_jsonl(run / "eval.jsonl")[-1]["step"] == 40
    reset_log = (tmp_path / "logs" / "reset.log").read_text()
    assert "Traceback" not in reset_log
    for log in (tmp_path / "logs").glob("*.log"):
        assert "Traceback" not in log.read_text(), log.name


@pytest.mark.slow
def test_learner_checkpoints_on_sigterm_and_resumes(tmp_path, support_stack):
    """SIGTERM (the launcher stopping the stack, systemd): the learner cuts its episode after the step in flight,
    checkpoints there (no step-count checkpoint is due) and exits 143; started again, it resumes."""
    import signal

    run = tmp_path / "run"
    args = ["-m", "ros_nodes.learner_node", "--ros-args", "-p", f"out:={run}", "-p", "steps:=40",
            "-p", "seed_steps:=30", "-p", "batch_size:=8", "-p", "hidden_dim:=32", "-p", "episode_steps:=20",
            "-p", "eval_every:=0", "-p", "eval_episodes:=1", "-p", "checkpoint_every:=1000",
            "-p", "image_size:=48", "-p", "crop_size:=40"]
    learner = start(*args)
    wait_for(lambda: (run / "train.jsonl").exists() and read_jsonl(run / "train.jsonl"), 240,
             "the learner's first episode")
    learner.send_signal(signal.SIGTERM)
    out = learner.communicate(timeout=60)[0]
    assert learner.returncode == 128 + signal.SIGTERM, out[-3000:]
    saved = load_checkpoint(run / "checkpoint.pt")["counters"]["env_steps"]
    assert 20 <= saved < 40 and "Traceback" not in out, out[-3000:]
    assert f"stopped at env step {saved}; it resumes from its checkpoint at env step {saved}" in out
    assert read_jsonl(run / "train.jsonl")[-1]["step"] == saved
    resumed = start(*args)
    try:
        out = resumed.communicate(timeout=300)[0]
    except subprocess.TimeoutExpired:
        raise AssertionError(f"the resumed learner did not finish:\n{stop(resumed)[-3000:]}") from None
    assert resumed.returncode == 0, out[-3000:]
    assert "resuming the run" in out
    summary = _last_json(out)
    assert summary["env_steps"] == 40
    assert summary["env_stats"]["steps"] == 40 - saved + 20  # only the lost part is redone, plus the evaluation


@pytest.mark.slow
def test_watchdog_stops_a_move_when_commands_stop(tmp_path):
    twin = start("-m", "ros_nodes.twin_node", "--ros-args", "-p", "speed_m_per_s:=0.005",
                 "-p", "watchdog_timeout_s:=0.4", "-p", "small_rate_hz:=2.0", "-p", "raw_rate_hz:=0.0")
    probe = Probe()
    try:
        poses, results, statuses = [], [], []
        probe.node.create_subscription(contract.POSE.type, contract.POSE.name, poses.append, contract.POSE.qos_sub)
        probe.node.create_subscription(contract.COMMAND_RESULT.type, contract.COMMAND_RESULT.name, results.append,
                                       contract.COMMAND_RESULT.qos_sub)
        probe.node.create_subscription(contract.DRIVER_STATUS.type, contract.DRIVER_STATUS.name,
                                       lambda m: statuses.append({kv.key: kv.value for kv in m.status[0].values}),
                                       contract.DRIVER_STATUS.qos_sub)
        pub = probe.node.create_publisher(contract.MOVE.type, contract.MOVE.name, contract.MOVE.qos_pub)
        # Poses come from the arm's worker thread as soon as it runs; /uarm/status from the node's executor, which
        # starts only once the cameras are built (seconds on a loaded machine): wait for both, or the move would
        # sit unread and its wall time would measure the node's start.
        wait_for(lambda: pub.get_subscription_count() > 0 and poses and statuses, 60, "the twin node")
        start_x = poses[-1].point.x
        msg = Vector3Stamped()
        msg.header.stamp = probe.node.get_clock().now().to_msg()
        msg.vector.x = 0.015  # 15 mm at 5 mm/s would take 3 s: the watchdog must cut it after 0.4 s
        pub.publish(msg)
        result = wait_for(lambda: results[-1] if results else None, 10, "the move's result")
        values = {kv.key: kv.value for kv in result.values}
        assert values["reason"] == "interrupted", (result.message, values)
        # Physical, not wall-clock: however slowly this machine runs the twin, a move the watchdog did not cut would
        # cover the whole 15 mm (a twin behind real time covers less per wall second, never more).
        travelled = float(values["x"]) - start_x
        assert 0.0 < travelled < 0.012, travelled
        wait_for(lambda: statuses[-1].get("watchdog_stops") == "1", 5, "watchdog_stops 1 in /uarm/status")
        # A stopped arm stays put: compare poses across the next few idle publications (10 Hz).
        seen, first = len(poses), poses[-1].point.x
        wait_for(lambda: len(poses) >= seen + 4, 5, "more poses")
        assert abs(poses[-1].point.x - first) < 1e-4
    finally:
        probe.close()
        stop(twin)


@pytest.mark.parametrize("args, message", [
    (["-m", "ros_nodes.twin_node", "--ros-args", "-p", "max_step_m:=0.5"], "max_step_m"),
    (["-m", "ros_nodes.target_node", "--ros-args", "-p", "camera:=side"], "camera must be one of"),
    (["-m", "ros_nodes.learner_node", "--ros-args", "-p", "mode:=turbo"], "parameter mode must be one of sync, async"),
])
@pytest.mark.slow
def test_invalid_parameters_are_refused_at_start(args, message):
    proc = start(*args)
    out = proc.communicate(timeout=60)[0]
    assert proc.returncode == 2, out[-2000:]
    assert message in out


@pytest.mark.slow
def test_the_launcher_names_a_node_that_dies(tmp_path):
    proc = sslrl("up", "twin", "--quiet", "--log-dir", str(tmp_path), "--set", "twin.max_step_m=0.5", timeout=120)
    assert proc.returncode == 2  # a refused parameter is an input error, for the launcher as for the node
    assert "node 'twin' refused its input (exit code 2)" in proc.stderr


@pytest.mark.slow
def test_a_reset_fault_pauses_the_learner_and_it_carries_on_to_its_step_count(tmp_path):
    """The reset node goes away between two episodes (a crashed routine): the next reset is a fault, not an
    episode; the learner checkpoints, says so on /learner/status with its retry delay, and once the reset is
    back it finishes the requested steps with every stored transition a real step."""
    run = tmp_path / "run"
    support = start("-m", "sslrl", "up", "twin", "--only", "twin,target,calibration", "--quiet",
                    "--log-dir", str(tmp_path / "logs"), *FAST_STACK, "--set", "twin.speed_m_per_s=0.15")
    reset_args = ("-m", "ros_nodes.reset_node", "--ros-args", "-p", "cube_size_m:=0.025")
    reset = start(*reset_args)
    probe = Probe()
    learner = None
    try:
        states, moves = [], []
        probe.node.create_subscription(contract.LEARNER_STATUS.type, contract.LEARNER_STATUS.name,
                                       lambda m: states.append({kv.key: kv.value for kv in m.values} | {
                                           "message": m.message, "level": m.level}),
                                       contract.LEARNER_STATUS.qos_sub)
        probe.node.create_subscription(contract.MOVE.type, contract.MOVE.name, moves.append, contract.MOVE.qos_sub)
        learner = start("-m", "ros_nodes.learner_node", "--ros-args", "-p", f"out:={run}", "-p", "steps:=40",
                        "-p", "seed_steps:=30", "-p", "batch_size:=8", "-p", "hidden_dim:=32",
                        "-p", "episode_steps:=20", "-p", "eval_every:=0", "-p", "eval_episodes:=1",
                        "-p", "checkpoint_every:=20", "-p", "image_size:=48", "-p", "crop_size:=40",
                        "-p", "reset_wait_s:=2.0", "-p", "fault_backoff_s:=1.0", "-p", "fault_retries:=8")
        wait_for(lambda: moves, 240, "the first move of the first episode")
        stop(reset)  # gone while the first episode runs: the second reset finds no reset service
        try:
            wait_for(lambda: any(s["state"] == "retrying" for s in states), 120, "the learner to report its retry")
        except AssertionError as exc:
            raise AssertionError(f"{exc}; status {states[-5:]}; learner said:\n{stop(learner)[-3000:]}") from None
        # the latched topic keeps the current state (depth 1): the retry names the fault and its delay
        retrying = next(s for s in states if s["state"] == "retrying")
        assert "is the reset node running" in retrying["message"] and float(retrying["retry_in_s"]) > 0, retrying
        assert retrying["level"] == contract.LEARNER_STATUS.type.WARN
        reset = start(*reset_args)
        out = learner.communicate(timeout=300)[0]
        assert learner.returncode == 0, out[-3000:]
        summary = _last_json(out)
        assert summary["env_steps"] == 40 and summary["faults"] >= 1
        assert {"fault", "retrying", "running", "finished"} <= set(summary["status_changes"])
        wait_for(lambda: states[-1]["state"] == "finished", 10, "the finished state on /learner/status")
        faults = read_jsonl(run / "faults.jsonl")
        assert faults and all(f["where"] == "reset" and f["step"] == 20 for f in faults), faults
        episodes = read_jsonl(run / "train.jsonl")
        assert [e["episode_length"] for e in episodes] == [20, 20] and not any(e.get("cut_by_fault") for e in
                                                                                 episodes)
        counters = load_checkpoint(run)["counters"]
        # exactly the 40 steps that happened are stored: no transition for the failed reset
        assert counters["env_steps"] == 40 and counters["replay_transitions"] == 40
        # the moves on the wire: 40 training steps and the 20 of the final evaluation, nothing for the fault
        assert summary["env_stats"]["steps"] == 60
        assert "fault at env step 20 (reset)" in out and "learner fault:" in out
        reset_log, reset = stop(reset), None
        # the restarted reset node served the second training episode and the evaluation, and counts every call
        totals = re.findall(r"\[resets: calls (\d+), succeeded (\d+), failed (\d+), aborted (\d+), joined (\d+), "
                            r"busy (\d+), attempts (\d+), retries (\d+)\]", reset_log)
        assert totals, reset_log[-2000:]
        calls, succeeded, failed, aborted, joined, busy, attempts, retries = map(int, totals[-1])
        assert calls == succeeded + failed + aborted + joined + busy and succeeded >= 2 and attempts >= succeeded
    finally:
        if learner is not None and learner.poll() is None:
            stop(learner)
        probe.close()
        if reset is not None:
            stop(reset)
        stop(support)
