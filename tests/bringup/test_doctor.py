"""``sslrl doctor``: the twin and the serial emulator pass; broken setups fail with the fix named."""

from __future__ import annotations

import os

import imageio.v2 as imageio
import numpy as np
import pytest

from sslrl.bringup import doctor
from tests.ros.helpers import sslrl


@pytest.mark.slow
def test_doctor_passes_against_the_twin_and_the_serial_emulator():
    proc = sslrl("doctor", "--twin", "--camera-seconds", "0.3", timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    out = proc.stdout
    assert "[PASS] uArm firmware: version V4" in out
    assert "[PASS] camera top (twin render): 640x480" in out and "[PASS] camera front (twin render): 640x480" in out
    assert "[PASS] calibration top" in out and "[PASS] ROS discovery" in out
    assert "all required checks passed" in out


def test_doctor_fails_on_a_missing_port_and_a_missing_camera(tmp_path):
    proc = sslrl("doctor", "--port", str(tmp_path / "ttyACM9"), "--cameras", "57", "--camera-seconds", "0.2",
                 "--calibration-dir", str(tmp_path), timeout=120)
    assert proc.returncode == 1, proc.stdout + proc.stderr
    out = proc.stdout
    assert f"[FAIL] serial port {tmp_path / 'ttyACM9'}: does not exist" in out
    assert "fix: connect the arm, or pass its device with --port" in out
    assert "[FAIL] camera 57: could not be opened" in out and "fix: pass an existing camera with --cameras" in out
    assert "[FAIL] calibration top: no calibration file" in out
    assert "required check(s) failed" in out


def test_a_port_without_permissions_names_the_group_to_join(tmp_path):
    port = tmp_path / "ttyACM0"
    port.write_text("")
    os.chmod(port, 0o660)
    gid = os.stat(port).st_gid
    denied = doctor.check_port_permissions(str(port), uid=65534, gids=[65534])
    assert not denied.ok and denied.required
    assert "usermod -aG" in denied.fix and "no read/write access" in denied.detail
    allowed = doctor.check_port_permissions(str(port), uid=65534, gids=[gid])  # a member of the port's group
    assert allowed.ok, allowed


def test_the_uarm_is_found_by_its_usb_id_in_sysfs(tmp_path):
    dev = tmp_path / "1-2"
    (dev / "1-2:1.0" / "tty" / "ttyACM3").mkdir(parents=True)
    (dev / "idVendor").write_text("2341\n")
    (dev / "idProduct").write_text("0042\n")
    other = tmp_path / "1-3"
    other.mkdir()
    (other / "idVendor").write_text("046d\n")
    (other / "idProduct").write_text("0825\n")
    result = doctor.check_usb_arm(sysfs=tmp_path)
    assert result.ok and "/dev/ttyACM3" in result.detail


def test_a_camera_from_a_video_file_and_calibrations_checked_by_size_identity_and_quality(tmp_path, monkeypatch):
    import dataclasses

    from calibration.camera_model import ResidualStats
    from calibration.storage import load_calibration, save_calibration

    video = tmp_path / "cam.mp4"
    with imageio.get_writer(video, fps=30, codec="libx264", macro_block_size=16) as writer:
        for i in range(40):
            writer.append_data(np.full((480, 640, 3), i * 5, np.uint8))
    result = doctor.check_camera(str(video), seconds=0.5)
    assert result.ok and result.detail.startswith("640x480 at"), result
    assert doctor._delivered_size(result) == (640, 480)
    saved = load_calibration(doctor.ROOT / "config" / "calibration" / "twin_top.yaml")
    save_calibration(dataclasses.replace(saved, camera_id="by-id/usb-Cam_A-video-index0"), tmp_path / "robot_top.yaml")
    device = tmp_path / "video0"
    device.write_text("")
    os.utime(device, None)  # a device touched after calibrating (every reboot does it) is not a finding
    identity = {"value": "by-id/usb-Cam_A-video-index0"}
    monkeypatch.setattr("calibration.intrinsics_cli.camera_identity", lambda _device: identity["value"])
    same = doctor.check_calibration(tmp_path, "robot", "top", str(device), (640, 480))
    assert same.ok and "usb-Cam_A" in same.detail, same
    identity["value"] = "by-id/usb-Cam_B-video-index0"
    swapped = doctor.check_calibration(tmp_path, "robot", "top", str(device), (640, 480))
    assert not swapped.ok and "belongs to camera by-id/usb-Cam_A" in swapped.detail and "Cam_B" in swapped.detail
    smaller = doctor.check_calibration(tmp_path, "robot", "top", None, (320, 240))
    assert not smaller.ok and "delivers 320x240" in smaller.detail
    for heldout in (ResidualStats(24, float("nan"), float("nan"), float("nan"), float("nan")),
                    ResidualStats(24, 999.0, 999.0, 999.0, 999.0)):
        quality = dataclasses.replace(saved.quality, heldout_mm=heldout)
        save_calibration(dataclasses.replace(saved, quality=quality), tmp_path / "robot_top.yaml")
        bad = doctor.check_calibration(tmp_path, "robot", "top")
        assert not bad.ok and "heldout_mm" in bad.detail or "held-out error" in bad.detail, bad
        assert "recalibrate" in bad.fix


def test_drift_check_notices_a_bumped_camera():
    from calibration.storage import load_calibration
    from sim_twin import TwinConfig, UArmTwin

    calibration = load_calibration(doctor.ROOT / "config" / "calibration" / "twin_top.yaml")
    twin = UArmTwin(TwinConfig(fast_render=True), seed=0)
    twin.move_to(np.array(doctor.TWIN_START_MM))
    tag = twin.position_mm() + np.asarray(calibration.tag_offset_mm)
    frame = twin.render("top")
    assert doctor.check_drift(calibration, frame, tag).ok
    bumped = np.roll(frame, 12, axis=1)  # the camera turned by about one degree
    result = doctor.check_drift(calibration, bumped, tag)
    assert not result.ok and "px from where the calibration puts it" in result.detail and "bumped" in result.fix


def test_fast_dds_and_discovery_checks():
    good = doctor.check_fastdds({})
    assert all(r.ok for r in good)
    bad = doctor.check_fastdds({"FASTRTPS_DEFAULT_PROFILES_FILE": "/nonexistent.xml",
                                "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"})
    assert not any(r.ok for r in bad)
    assert "export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST" in bad[1].fix


def test_udev_rules_name_the_arm_and_each_camera(tmp_path):
    for index, (node, usb) in enumerate([("video0", "1-1:1.0"), ("video2", "1-4:1.0")]):
        (tmp_path / node).mkdir()
        (tmp_path / node / "index").write_text("0\n")
        (tmp_path / node / "name").write_text(f"USB Camera {index}\n")
        target = tmp_path / "devices" / usb
        target.mkdir(parents=True)
        (tmp_path / node / "device").symlink_to(target)
    (tmp_path / "video1").mkdir()
    (tmp_path / "video1" / "index").write_text("1\n")  # a metadata node: no rule
    rules = doctor.udev_rules(tmp_path)
    assert ('SUBSYSTEM=="tty", ATTRS{idVendor}=="2341", ATTRS{idProduct}=="0042", SYMLINK+="uarm", '
            'MODE="0660", GROUP="dialout"') in rules
    assert 'KERNELS=="1-1:1.0"' in rules and 'SYMLINK+="cam_top"' in rules
    assert 'KERNELS=="1-4:1.0"' in rules and 'SYMLINK+="cam_front"' in rules
    assert "video1" not in rules and "/etc/udev/rules.d/99-sslrl.rules" in rules and "udevadm trigger" in rules


def test_arm_drift_check_moves_the_arm_over_its_serial_port_and_finds_the_tag():
    import threading

    from sim_twin.serial_emulator import UArmSerialEmulator

    lock = threading.Lock()
    emulator = UArmSerialEmulator(dialect="4.x", twin_lock=lock).start()
    try:
        def grab():
            with lock:
                return emulator.twin.render("top")

        results = doctor.arm_drift_checks(emulator.device_path, {"top": grab},
                                          doctor.ROOT / "config" / "calibration", prefix="twin", settle_s=0.3)
        with lock:
            tip = emulator.twin.position_mm()
    finally:
        emulator.stop()
    assert np.linalg.norm(tip - np.array(doctor.TWIN_START_MM)) < 1.0
    assert len(results) == 1 and results[0].ok, results
    failed = doctor.arm_drift_checks("/dev/null-uarm", {"top": grab}, doctor.ROOT / "config" / "calibration")
    assert not failed[0].ok and "could not move the arm" in failed[0].detail
