"""`sslrl view` on the running twin stack, spoken to as the Foxglove app does; the dry run's driver against the
emulated firmware; jog and touch-off through the running driver."""

from __future__ import annotations

import json
import os
import re
import signal
import sys
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
from geometry_msgs.msg import PointStamped, Vector3Stamped

from ros_nodes import contract
from sslrl.view import topics
from sslrl.view.client import FoxgloveClient
from tests.ros.helpers import FAST_STACK, Probe, sslrl, start, stop, wait_for

MOTION_COMMANDS = ("G0", "G1", "G2201", "G2202", "G2204", "G2205")
try:
    import uarm.safety as safety  # issue 13's one safety geometry, where this tree has it
except ImportError:
    safety = None


def _twin_serial_safety(tmp_path, floor_below_table: bool = False) -> tuple[list[str], object]:
    """--set arguments for twin-serial: the twin's table at the default height; with ``floor_below_table`` the
    driver may press the cup onto it (touch-off). Returns (arguments, the driver's site safety file or None)."""
    if safety is None:  # the driver's own workspace parameters
        return (["--set", "uarm_driver.workspace_min=[0.10,-0.20,-0.01]"] if floor_below_table else []), None
    args = ["--set", f"twin.safety_file={safety.DEFAULT_PATH}"]
    if not floor_below_table:
        return args, None
    site = tmp_path / "driver_safety.yaml"
    site.write_text("table_z_m: -0.01\nmin_tool_height_m: 0.0\n")  # a rough guess below the real table (z 0)
    return [*args, "--set", f"uarm_driver.safety_file={site}"], site


def _without_fast_physics() -> list[str]:
    """FAST_STACK minus twin.real_time=false: moves take real time."""
    pairs = zip(FAST_STACK[::2], FAST_STACK[1::2], strict=True)
    return [a for flag, value in pairs if value != "twin.real_time=false" for a in (flag, value)]


def _port_from_log(log_dir, proc) -> int:
    def port():
        if proc.poll() is not None:
            raise AssertionError(f"the stack exited ({proc.returncode}): {proc.communicate()[0][-3000:]}")
        path = log_dir / "view.log"
        match = re.search(r"listening on ws://127\.0\.0\.1:(\d+)", path.read_text()) if path.exists() else None
        return int(match.group(1)) if match else None

    return wait_for(port, 120, "the view's WebSocket server to start")


def _token_from_log(log_dir) -> str:
    """The control token the view printed at start (as Jupyter prints its URL)."""
    match = re.search(r"with the token: ws://\S+\?token=(\S+)", (log_dir / "view.log").read_text())
    assert match, (log_dir / "view.log").read_text()[-2000:]
    return match.group(1)


@pytest.fixture
def viewed_stack(tmp_path):
    """Twin (real time, slow moves), target, calibration (saved twin map) and reset nodes, with the view."""
    logs = tmp_path / "logs"
    fast = _without_fast_physics()
    proc = start("-m", "sslrl", "up", "twin", "--only", "twin,target,calibration,reset", "--view", "--view-port",
                 "0", "--quiet", "--log-dir", str(logs), *fast, "--set", "twin.speed_m_per_s=0.02")
    try:
        yield proc, logs, _port_from_log(logs, proc)
    finally:
        out = stop(proc)
        for log in logs.glob("*.log"):
            assert "Traceback" not in log.read_text(), f"{log.name}:\n{log.read_text()[-3000:]}\n{out[-2000:]}"


@pytest.mark.slow
def test_view_serves_frames_scene_and_stops_the_arm(viewed_stack):
    proc, logs, port = viewed_stack
    probe = Probe("view_test_probe")
    poses: list = []
    results: list = []
    probe.node.create_subscription(contract.POSE.type, contract.POSE.name, poses.append, contract.POSE.qos_sub)
    probe.node.create_subscription(contract.COMMAND_RESULT.type, contract.COMMAND_RESULT.name, results.append,
                                   contract.COMMAND_RESULT.qos_sub)
    goal_pub = probe.node.create_publisher(contract.GOAL.type, contract.GOAL.name, contract.GOAL.qos_pub)
    client = FoxgloveClient(f"ws://127.0.0.1:{port}/?token={_token_from_log(logs)}")
    try:
        assert client.subprotocol in ("foxglove.sdk.v1", "foxglove.websocket.v1")
        camera = topics.camera_image("top")
        for topic in (camera, topics.TARGET_DEBUG, topics.TARGET_MASK, topics.SCENE, topics.OPERATOR_LOG,
                      topics.TARGET_STATUS):
            client.subscribe(topic)

        # Camera frames: decodable JPEG of the learner's small frames (FAST_STACK: 48x48).
        stamp, payload = client.wait_messages(camera, 2, 120)[-1]
        image = client.decode(camera, payload)
        assert image.format == "jpeg"
        frame = cv2.imdecode(np.frombuffer(image.data, np.uint8), cv2.IMREAD_COLOR)
        assert frame is not None and frame.shape == (48, 48, 3) and frame.std() > 5
        debug = client.decode(topics.TARGET_DEBUG, client.wait_messages(topics.TARGET_DEBUG, 1, 120)[-1][1])
        assert cv2.imdecode(np.frombuffer(debug.data, np.uint8), cv2.IMREAD_COLOR).shape == (480, 640, 3)
        mask = client.decode(topics.TARGET_MASK, client.wait_messages(topics.TARGET_MASK, 1, 60)[-1][1])
        mask = cv2.imdecode(np.frombuffer(mask.data, np.uint8), cv2.IMREAD_GRAYSCALE)
        assert mask.shape == (480, 640) and 0 < (mask > 128).mean() < 0.2  # the cube's pixels, not the scene
        # The target node's verdict on each frame, with its reason when it refuses ("no target: ...").
        verdict = client.decode(topics.TARGET_STATUS, client.wait_messages(topics.TARGET_STATUS, 1, 60)[-1][1])
        assert isinstance(verdict["found"], bool) and verdict["message"]
        assert verdict["found"] or verdict["message"].startswith("no target: ")

        # The scene's tip is where /uarm/pose says the arm is (idle arm: the newest pose).
        wait_for(lambda: poses, 60, "poses")

        def scene_matches_pose():
            for _, payload in reversed(client.messages[topics.SCENE][-5:]):
                entities = {e.id: e for e in client.decode(topics.SCENE, payload).entities}
                if "tip" in entities and "move_box" in entities:
                    p = entities["tip"].spheres[0].pose.position
                    q = poses[-1].point
                    assert entities["tip"].frame_id == contract.BASE_FRAME
                    return np.allclose([p.x, p.y, p.z], [q.x, q.y, q.z], atol=1e-4)
            return False

        wait_for(scene_matches_pose, 60, "a scene update whose tip matches /uarm/pose")

        # A slow goal (100 mm at 20 mm/s); the view's e-stop stops it on the way.
        wait_for(lambda: goal_pub.get_subscription_count() > 0, 30, "the twin to subscribe to goals")
        start_z = poses[-1].point.z
        goal = PointStamped()
        goal.header.stamp = probe.node.get_clock().now().to_msg()
        goal.header.frame_id = contract.BASE_FRAME
        goal.point.x, goal.point.y, goal.point.z = poses[-1].point.x, poses[-1].point.y, start_z - 0.10
        key = contract.stamp_to_str(goal.header.stamp)
        goal_pub.publish(goal)
        time.sleep(1.0)  # the scenario: one second into a five-second move (the driver publishes no pose mid-move)
        answer = client.call("/sslrl/estop", timeout=30)
        assert answer["success"], answer
        result = wait_for(lambda: next((r for r in results if any(kv.value == key for kv in r.values)), None), 30,
                          "the goal's result")
        assert result.message.startswith(("stopped", "interrupted")), result.message  # without / with the latch
        stopped_z = float({kv.key: kv.value for kv in result.values}["z"])
        assert stopped_z > start_z - 0.08, "the arm went (nearly) all the way: the stop came too late"
        seen = len(poses)
        wait_for(lambda: len(poses) >= seen + 5, 10, "poses after the stop")
        assert abs(poses[-1].point.z - stopped_z) < 5e-4, "the arm kept moving after the e-stop"

        # Every call is logged: on the view's channel and in its log.
        entry = client.decode(topics.OPERATOR_LOG, client.wait_messages(topics.OPERATOR_LOG, 1, 10)[-1][1])
        assert entry["service"] == "/sslrl/estop" and entry["success"]
        wait_for(lambda: "operator /sslrl/estop" in (logs / "view.log").read_text(), 10, "the call in view.log")
        resumed = client.call("/sslrl/resume")
        assert "learner" in resumed["message"], resumed  # says what it did for the learner (none runs here)
    finally:
        client.close()
        probe.close()


def _child_pid(parent: int, module: str) -> int | None:
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if int(stat.rsplit(")", 1)[1].split()[1]) == parent and module.encode() in cmdline:
            return int(entry.name)
    return None


@pytest.mark.slow
def test_killing_the_view_never_stops_the_learner(tmp_path):
    """`kill -9` of the view under `up twin --view` with a learner running: the view is started again within 5 s
    and serves again, the learner reaches its step count, the stack never stops."""
    logs, run = tmp_path / "logs", tmp_path / "run"
    proc = start("-m", "sslrl", "up", "twin", "--only", "twin,target,calibration,reset,learner", "--view",
                 "--view-port", "0", "--quiet", "--log-dir", str(logs), "--set", f"learner.out={run}",
                 "--set", "learner.steps=40", *FAST_STACK)
    try:
        _port_from_log(logs, proc)
        view = wait_for(lambda: _child_pid(proc.pid, "sslrl.view.node"), 30, "the view's process")
        assert proc.poll() is None and not (run / "train.jsonl").exists(), "the learner was done before the kill"
        os.kill(view, signal.SIGKILL)
        killed = time.monotonic()
        # The launcher's part is strict: a new view process within 5 s (its first backoff is 0.5 s). Its start-up
        # (Python, rclpy, discovery) takes ~2 s on an idle machine, 10-60 s on this 2-core one under a load of
        # 25-45 (measured): bounded loosely.
        wait_for(lambda: _child_pid(proc.pid, "sslrl.view.node") not in (None, view), 5.0, "a new view process")
        restarted_s = time.monotonic() - killed

        def listening_again():
            text = (logs / "view.log").read_text()
            return "restarted" in text and re.search(r"listening on ws://127\.0\.0\.1:(\d+)",
                                                     text.split("restarted", 1)[1])

        port = int(wait_for(listening_again, 240.0, "the view to listen again", poll=0.05).group(1))
        back_s = time.monotonic() - killed
        client = FoxgloveClient(f"ws://127.0.0.1:{port}")
        client.wait(lambda: len(client.channels) >= 15, 30, "the restarted view's channels")
        client.close()
        out = proc.communicate(timeout=400)[0]
    except AssertionError as exc:
        raise AssertionError(f"{exc}\nthe stack said:\n{stop(proc)[-4000:]}") from None
    finally:
        stop(proc)
    assert proc.returncode == 0, out[-3000:]
    assert "node 'view' (not critical) died with exit code -9; restarting it" in out, out[-3000:]
    assert "stopping the stack through" not in out
    assert "learner finished" in out
    episodes = [json.loads(line) for line in (run / "train.jsonl").read_text().splitlines()]
    assert sum(e["episode_length"] for e in episodes) == 40, episodes
    print(f"kill -9 of the view: a new view process after {restarted_s:.2f} s, listening after {back_s:.2f} s")


def test_dry_run_driver_sends_no_motion_to_the_arm(tmp_path):
    from sim_twin import TwinConfig, UArmTwin
    from sim_twin.serial_emulator import UArmSerialEmulator

    link = tmp_path / "uarm"
    emulator = UArmSerialEmulator(UArmTwin(TwinConfig(fast_render=True, firmware="4.x"), seed=0), dialect="4.x",
                                  link=link)
    received: list[str] = []
    lock = threading.Lock()
    original = emulator.firmware.receive_line

    def counting(line, now):
        with lock:
            received.append(line.strip())
        return original(line, now)

    emulator.firmware.receive_line = counting
    emulator.start()
    driver = start("-m", "sslrl.bringup.dry_run", "--ros-args", "-p", f"port:={link}")
    probe = Probe("dry_run_probe")
    try:
        results: list = []
        probe.node.create_subscription(contract.COMMAND_RESULT.type, contract.COMMAND_RESULT.name, results.append,
                                       contract.COMMAND_RESULT.qos_sub)
        poses: list = []
        probe.node.create_subscription(contract.POSE.type, contract.POSE.name, poses.append, contract.POSE.qos_sub)
        move_pub = probe.node.create_publisher(contract.MOVE.type, contract.MOVE.name, contract.MOVE.qos_pub)
        goal_pub = probe.node.create_publisher(contract.GOAL.type, contract.GOAL.name, contract.GOAL.qos_pub)
        wait_for(lambda: poses and move_pub.get_subscription_count() and goal_pub.get_subscription_count(), 60,
                 "the dry-run driver")
        for i in range(3):
            move = Vector3Stamped()
            move.header.stamp = probe.node.get_clock().now().to_msg()
            move.vector.x = 0.01
            move_pub.publish(move)
            wait_for(lambda n=i: len(results) > n, 20, "the move's result")
        goal = PointStamped()
        goal.header.stamp = probe.node.get_clock().now().to_msg()
        goal.point.x, goal.point.y, goal.point.z = 0.22, 0.0, 0.10
        goal_pub.publish(goal)
        wait_for(lambda: len(results) > 3, 20, "the goal's result")
        assert all(r.level == r.ERROR and "dry run" in r.message for r in results), [r.message for r in results]

        def call(service, request):
            client = probe.node.create_client(service.type, service.name)
            assert client.wait_for_service(timeout_sec=20)
            future = client.call_async(request)
            return wait_for(lambda: future.result() if future.done() else None, 20, service.name)

        assert call(contract.PUMP, contract.PUMP.type.Request(data=True)).success is False
        reset = call(contract.RESET, contract.RESET.type.Request())
        assert reset.success and "dry run" in reset.message
        with lock:
            seen = list(received)
        assert any(line.startswith("#") and "P2203" in line for line in seen), seen[:10]  # the driver did talk
        motion = [line for line in seen if line.split(" ")[1:2] and line.split(" ")[1] in MOTION_COMMANDS]
        assert motion == [], motion
        assert not any("M2231 V1" in line for line in seen)  # the pump was never switched on
    finally:
        probe.close()
        stop(driver)
        emulator.stop()


@pytest.mark.slow
def test_dry_run_stack_draws_the_learners_actions_and_never_moves_the_arm(tmp_path):
    """`sslrl up twin-serial --dry-run --view`: the learner runs on the live cameras and reward, every move is
    refused by the read-only driver, and the view still draws each action."""
    logs = tmp_path / "logs"
    link = tmp_path / "uarm"
    proc = start("-m", "sslrl", "up", "twin-serial", "--dry-run", "--view", "--view-port", "0", "--quiet",
                 "--log-dir", str(logs), "--set", f"twin.serial_link={link}", "--set", f"uarm_driver.port={link}",
                 "--set", f"learner.out={tmp_path / 'run'}", "--set", "learner.steps=100000",
                 *_without_fast_physics(), *_twin_serial_safety(tmp_path)[0])
    probe = Probe("dry_stack_probe")
    poses: list = []
    probe.node.create_subscription(contract.POSE.type, contract.POSE.name, poses.append, contract.POSE.qos_sub)
    client = None
    try:
        client = FoxgloveClient(f"ws://127.0.0.1:{_port_from_log(logs, proc)}")
        for topic in (topics.ACTION, topics.SCENE, topics.DRIVER, topics.LEARNER):
            client.subscribe(topic)
        actions = client.wait_messages(topics.ACTION, 5, 240)

        def learner_says_running():  # the learner's own /learner/status, shown on the view's learner channel
            # Any message since the subscription: refused moves may keep the learner "retrying" for a while.
            for _, payload in list(client.messages[topics.LEARNER]):
                status = client.decode(topics.LEARNER, payload).get("status")
                if status and status["state"] == "running":
                    return True
            return False

        client.wait(learner_says_running, 90, "the learner's own status in the view")
        assert all(len(client.decode(topics.ACTION, p)["data"]) == 3 for _, p in actions)

        def scene_with_action():
            for _, payload in client.messages[topics.SCENE][-5:]:
                if any(e.id == "action" for e in client.decode(topics.SCENE, payload).entities):
                    return True
            return False

        client.wait(scene_with_action, 30, "a scene update with the learner's action drawn")
        def refusals():
            for _, payload in client.messages[topics.DRIVER][-3:]:
                values = client.decode(topics.DRIVER, payload)["values"]
                if values.get("dry_run") == "true" and int(values.get("dry_run_refused", 0)) >= 1:
                    return True
            return False

        client.wait(refusals, 30, "the driver's status counting dry-run refusals")
        wait_for(lambda: len(poses) > 10, 30, "poses")
        z = [p.point.z for p in poses]
        x = [p.point.x for p in poses]
        assert max(z) - min(z) < 5e-4 and max(x) - min(x) < 5e-4, "the arm moved during a dry run"
    finally:
        if client is not None:
            client.close()
        probe.close()
        stop(proc)
    driver_log = (logs / "uarm_driver.log").read_text()
    assert "DRY RUN" in driver_log and "Traceback" not in driver_log


@pytest.fixture
def serial_twin(tmp_path):
    """The twin's emulated firmware and the real driver (the tip switch is reported), with a floor below the table
    so that touch-off can press the cup onto it. Yields the driver's site safety file (None without uarm.safety)."""
    link = tmp_path / "uarm"
    args, site = _twin_serial_safety(tmp_path, floor_below_table=True)
    proc = start("-m", "sslrl", "up", "twin-serial", "--only", "twin,uarm_driver", "--quiet",
                 "--log-dir", str(tmp_path / "logs"), "--set", f"twin.serial_link={link}",
                 "--set", f"uarm_driver.port={link}", "--set", "uarm_driver.speed_m_per_s=0.15", *args)
    yield site
    stop(proc)


@pytest.mark.slow
def test_jog_moves_by_millimetres_refuses_outside_the_workspace_and_touches_off(serial_twin, tmp_path):
    probe = Probe("jog_probe")
    poses: list = []
    probe.node.create_subscription(contract.POSE.type, contract.POSE.name, poses.append, contract.POSE.qos_sub)

    def jog(*args, code=0):
        out = sslrl("jog", *args, timeout=300)
        assert out.returncode == code, out.stdout + out.stderr
        assert "Traceback" not in out.stderr, out.stderr  # the spin thread ends before the node (a refusal too)
        return out

    try:
        wait_for(lambda: poses, 120, "the driver's pose")
        start_x, start_z = poses[-1].point.x * 1000, poses[-1].point.z * 1000
        out = jog("z", "-40")
        assert float(re.search(r"z (-?[\d.]+) mm", out.stdout).group(1)) == pytest.approx(start_z - 40, abs=1.0)
        jog("x", f"{290 - start_x:.1f}")  # to x 290 mm: inside the workspace (x up to 320 mm)
        outside = jog("x", "90", code=2)  # 380 mm: outside
        assert "outside the workspace" in outside.stderr and "nothing was sent" in outside.stderr
        time.sleep(0.5)
        assert abs(poses[-1].point.x - 0.29) < 1e-3, "a refused jog moved the arm"
        jog("x", "-90")  # back to x 200 mm, clear of the cube at x 230 mm
        jog("z", f"{10 - poses[-1].point.z * 1000:.1f}")  # 10 mm above the table

        site = serial_twin or tmp_path / "safety.site.yaml"
        touch = sslrl("jog", "touch-off", "--safety-file", str(site), timeout=300)
        fired = re.search(r"switch fired at z (-?[\d.]+) mm", touch.stdout)
        assert fired, touch.stdout + touch.stderr
        measured = float(fired.group(1))
        assert measured == pytest.approx(0.0, abs=1.0)  # the twin's table top is z = 0
        if safety is None:
            assert touch.returncode == 2 and "NOT stored" in touch.stderr
        else:
            assert touch.returncode == 0, touch.stdout + touch.stderr
            assert safety.load_safety_geometry(site).table_z_m == pytest.approx(measured / 1000, abs=1e-5)
        assert poses[-1].point.z > 0.005  # it retracted off the table
    finally:
        probe.close()


if __name__ == "__main__":
    sys.exit(pytest.main([__file__, "-q"]))
