"""``sslrl doctor``: one pass/fail line per bring-up check, with the fix when it fails.

Every check is a small function returning a :class:`CheckResult`. ``--twin`` runs the same checks against the
MuJoCo twin: the serial checks against the serial emulator started in this process, the camera checks against
the twin's renders. The exit code is 1 when a required check fails.
"""

from __future__ import annotations

import glob
import grp
import os
import stat
import threading
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
UARM_VID, UARM_PID = "2341", "0042"  # Arduino Mega 2560 (the uArm Swift Pro's controller)
CAMERA_SIZE = (640, 480)
MIN_FPS = 15.0
USB2_MBIT = 480.0


@dataclass(frozen=True)
class CheckResult:
    name: str
    ok: bool
    detail: str
    fix: str = ""
    required: bool = True

    def line(self) -> str:
        mark = "PASS" if self.ok else ("FAIL" if self.required else "WARN")
        text = f"[{mark}] {self.name}: {self.detail}"
        if not self.ok and self.fix:
            text += f"\n       fix: {self.fix}"
        return text


# ----------------------------------------------------------------------------------------------- the arm
def find_usb_serial(vid: str = UARM_VID, pid: str = UARM_PID, sysfs: Path = Path("/sys/bus/usb/devices")) -> list[dict]:
    """USB devices with this id, with their tty node when the kernel made one (sysfs, then pyserial)."""
    found = []
    for dev in sorted(sysfs.glob("*")):
        try:
            if (dev / "idVendor").read_text().strip() != vid or (dev / "idProduct").read_text().strip() != pid:
                continue
        except OSError:
            continue
        ttys = sorted({Path(p).name for p in glob.glob(str(dev / "*" / "tty" / "*"))}
                      | {Path(p).name for p in glob.glob(str(dev / "*" / "tty*")) if Path(p).name != "tty"})
        serial_file = dev / "serial"
        found.append({"sysfs": str(dev), "port": f"/dev/{ttys[0]}" if ttys else "",
                      "serial": serial_file.read_text().strip() if serial_file.exists() else ""})
    if not found:
        from serial.tools import list_ports

        for port in list_ports.comports():
            if port.vid is not None and f"{port.vid:04x}" == vid and f"{port.pid:04x}" == pid:
                found.append({"sysfs": "", "port": port.device, "serial": port.serial_number or ""})
    return found


def check_usb_arm(sysfs: Path = Path("/sys/bus/usb/devices")) -> CheckResult:
    found = find_usb_serial(sysfs=sysfs)
    name = f"uArm on USB ({UARM_VID}:{UARM_PID})"
    if not found:
        return CheckResult(name, False, "no USB device with this id",
                           "plug the arm's USB cable into this computer and switch the arm on (lsusb should list "
                           f"{UARM_VID}:{UARM_PID}); inside a VM or container, pass the USB device through")
    ports = ", ".join(d["port"] or "(no tty node)" for d in found)
    return CheckResult(name, True, f"found at {ports}")


def default_port() -> str:
    found = [d["port"] for d in find_usb_serial() if d["port"]]
    return found[0] if found else "/dev/ttyACM0"


def port_access(path: str, uid: int | None = None, gids: list[int] | None = None) -> tuple[bool, str, str]:
    """(read+write allowed, owning group name, mode) for a user; root may always."""
    st = os.stat(path)
    uid = os.geteuid() if uid is None else uid
    gids = [os.getegid(), *os.getgroups()] if gids is None else gids
    try:
        group = grp.getgrgid(st.st_gid).gr_name
    except KeyError:
        group = str(st.st_gid)
    mode = stat.filemode(st.st_mode)
    rw = stat.S_IRUSR | stat.S_IWUSR
    if uid == 0:
        allowed = True
    elif st.st_uid == uid:
        allowed = st.st_mode & rw == rw
    elif st.st_gid in gids:
        allowed = st.st_mode & (stat.S_IRGRP | stat.S_IWGRP) == stat.S_IRGRP | stat.S_IWGRP
    else:
        allowed = st.st_mode & (stat.S_IROTH | stat.S_IWOTH) == stat.S_IROTH | stat.S_IWOTH
    return allowed, group, mode


def check_port_permissions(port: str, uid: int | None = None, gids: list[int] | None = None) -> CheckResult:
    name = f"serial port {port}"
    if not os.path.exists(port):
        return CheckResult(name, False, "does not exist",
                           "connect the arm, or pass its device with --port (e.g. --port /dev/ttyACM0, or "
                           "/dev/uarm after installing the rules of `sslrl doctor --udev-rules`)")
    allowed, group, mode = port_access(port, uid, gids)
    if not allowed:
        return CheckResult(name, False, f"no read/write access ({mode}, group {group})",
                           f"add yourself to the port's group: `sudo usermod -aG {group} $USER`, then log out and "
                           "in again (or install the udev rules of `sslrl doctor --udev-rules`)")
    return CheckResult(name, True, f"read/write ({mode}, group {group})")


def check_firmware(port: str, boot_timeout_s: float = 5.0) -> CheckResult:
    from uarm.serial_client import SerialArmBackend

    name = "uArm firmware"
    if not os.path.exists(port):
        return CheckResult(name, False, f"{port} does not exist", "fix the serial port first (above)")
    backend = SerialArmBackend(port, boot_timeout_s=boot_timeout_s, reconnect_attempts=1)
    try:
        backend.connect()
        health = backend.health()
    except Exception as exc:  # noqa: BLE001 - any failure to talk to the arm is this check's finding
        return CheckResult(name, False, f"no answer on {port}: {exc}",
                           "check that no other program holds the port (sslrl up, a serial monitor), that the arm "
                           "has its 12 V supply, and power-cycle it")
    finally:
        backend.close()
    firmware, dialect = health.get("firmware", "unknown"), health.get("dialect", "unknown")
    if firmware == "unknown":
        return CheckResult(name, False, f"the arm answered but reported no firmware version (dialect {dialect})",
                           "flash the uArm Swift Pro firmware 3.x or 4.x with uArm Studio")
    return CheckResult(name, True, f"version {firmware} (dialect {dialect})")


# ----------------------------------------------------------------------------------------------- cameras
def _camera_source(spec: str):
    return int(spec) if spec.isdigit() else spec


def camera_device_path(spec: str) -> str | None:
    """The /dev node of a camera given as an index or a path (None for a video file or a missing index)."""
    path = f"/dev/video{spec}" if spec.isdigit() else spec
    return path if path.startswith("/dev/") and os.path.exists(path) else None


def measure_frames(grab, seconds: float) -> tuple[int, float, tuple[int, int] | None]:
    """Call ``grab()`` (-> HxWx3 array or None) for about ``seconds``: (frames, fps, (w, h) of the last).
    The first frame is not timed: opening a device (or a renderer) takes longer than a frame."""
    first = grab()
    if first is None:
        return 0, 0.0, None
    frames, size = 0, (int(first.shape[1]), int(first.shape[0]))
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        frame = grab()
        if frame is None:
            break
        frames += 1
        size = (int(frame.shape[1]), int(frame.shape[0]))
    elapsed = max(time.monotonic() - t0, 1e-6)
    return frames, frames / elapsed, size


def check_camera(spec: str, seconds: float = 1.0) -> CheckResult:
    import cv2

    name = f"camera {spec}"
    cap = cv2.VideoCapture(_camera_source(spec))
    try:
        if not cap.isOpened():
            listed = " ".join(sorted(glob.glob("/dev/video*"))) or "none"
            return CheckResult(name, False, "could not be opened",
                               f"pass an existing camera with --cameras (video devices here: {listed}; "
                               "`v4l2-ctl --list-devices` names them), check its cable, and that no other program "
                               "holds it")
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, CAMERA_SIZE[0])
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, CAMERA_SIZE[1])

        def grab():
            ok, frame = cap.read()
            return frame if ok else None

        frames, fps, size = measure_frames(grab, seconds)
    finally:
        cap.release()
    return _camera_result(name, frames, fps, size)


def _camera_result(name: str, frames: int, fps: float, size) -> CheckResult:
    if frames == 0:
        return CheckResult(name, False, "opened but delivered no frame",
                           "another program may hold the camera, or its USB link is short of bandwidth: unplug "
                           "and replug it, or use another port")
    if size != CAMERA_SIZE:
        return CheckResult(name, False, f"delivers {size[0]}x{size[1]}, not {CAMERA_SIZE[0]}x{CAMERA_SIZE[1]}",
                           "use a camera that supports 640x480 (`v4l2-ctl --list-formats-ext`)")
    detail = f"{size[0]}x{size[1]} at {fps:.1f} fps"
    if fps < MIN_FPS:
        return CheckResult(name, False, detail + f" (below {MIN_FPS:.0f} fps)",
                           "more light (auto exposure lengthens frames), MJPG format, or a less loaded USB port")
    return CheckResult(name, True, detail)


def _twin_render_result(name: str, frames: int, fps: float, size) -> CheckResult:
    """The twin's camera: its frames and size are checked like a camera's, its rate is information (it measures
    this machine's renderer, not a camera, and no advice about light or USB applies)."""
    if frames == 0 or size != CAMERA_SIZE:
        return _camera_result(name, frames, fps, size)
    return CheckResult(name, True, f"{size[0]}x{size[1]}, rendered at {fps:.1f} fps on this machine (information: "
                                   "the rate is this machine's renderer's, not a camera's)")


def usb_bus_of(device: str) -> tuple[str, float] | None:
    """(usb bus, its speed in Mbit/s) of a /dev/videoN node, from sysfs."""
    real = os.path.realpath(f"/sys/class/video4linux/{Path(device).name}/device")
    for part in real.split("/"):
        if part.startswith("usb") and part[3:].isdigit():
            try:
                speed = float(Path(f"/sys/bus/usb/devices/{part}/speed").read_text().strip())
            except (OSError, ValueError):
                speed = USB2_MBIT
            return part, speed
    return None


def check_usb_bandwidth(devices: list[str], fps: list[float]) -> CheckResult:
    name = "camera USB bandwidth"
    buses = [usb_bus_of(d) for d in devices]
    shared = [b for b in {b for b in buses if b} if sum(x == b for x in buses) > 1 and b[1] <= USB2_MBIT]
    if shared:
        bus, speed = shared[0]
        return CheckResult(name, False, f"{len(devices)} cameras share {bus} ({speed:.0f} Mbit/s); measured "
                           + ", ".join(f"{f:.1f}" for f in fps) + " fps",
                           "put the cameras on different USB controllers (`lsusb -t`), or use MJPG so two 640x480 "
                           "streams fit one USB 2.0 bus", required=False)
    return CheckResult(name, True, "cameras on separate USB buses" if len(devices) > 1 else "one camera",
                       required=False)


# ----------------------------------------------------------------------------------------------- calibration
def quality_problems(calibration) -> list[str]:
    """What is wrong with a calibration's quality figures: not finite, over the default gates, or empty."""
    import dataclasses
    import math

    from calibration.camera_model import ResidualStats
    from calibration.routine import QualityThresholds

    gates = QualityThresholds()
    q = calibration.quality
    problems = []
    for f in dataclasses.fields(q):
        value = getattr(q, f.name)
        if isinstance(value, ResidualStats):
            bad = [s for s in ("rms", "mean", "median", "max") if not math.isfinite(getattr(value, s))]
            if bad or value.count <= 0:
                problems.append(f"{f.name} {', '.join(bad) or 'count'} not a valid number")
    if q.heldout_mm.mean > gates.max_heldout_mean_mm or q.heldout_mm.max > gates.max_heldout_max_mm:
        problems.append(f"held-out error {q.heldout_mm.mean:.3g} / {q.heldout_mm.max:.3g} mm is over the gates "
                        f"{gates.max_heldout_mean_mm} / {gates.max_heldout_max_mm} mm")
    if q.reprojection_px.rms > gates.max_reprojection_rms_px:
        problems.append(f"reprojection RMS {q.reprojection_px.rms:.3g} px is over {gates.max_reprojection_rms_px} px")
    if q.on_table_mm is not None and (q.on_table_mm.mean > gates.max_on_table_mean_mm
                                      or q.on_table_mm.max > gates.max_on_table_max_mm):
        problems.append(f"on-table error {q.on_table_mm.mean:.3g} / {q.on_table_mm.max:.3g} mm is over the gates")
    height = q.on_table_height_error_mm
    if height is not None and not math.isfinite(height):
        problems.append("on_table_height_error_mm not a valid number")
    return problems


def check_calibration(directory: Path, prefix: str, camera: str, device: str | None = None,
                      frame_size: tuple[int, int] | None = None) -> CheckResult:
    """The saved map: loads, has valid quality figures, matches the frames' size and the camera's identity
    (the serial number or USB path its intrinsics were fitted with). Whether the camera moved since is the
    drift check's job: a file's age says nothing about that."""
    from calibration.errors import CalibrationFileError
    from calibration.intrinsics import intrinsics_path, load_intrinsics
    from calibration.intrinsics_cli import camera_identity
    from calibration.storage import load_calibration

    path = Path(directory) / f"{prefix}_{camera}.yaml"
    name = f"calibration {camera}"
    calibrate = ("`sslrl calibrate --twin`" if prefix == "twin"
                 else "`sslrl up robot --calibrate` (or call /calibration/run)")
    try:
        calibration = load_calibration(path, camera=camera)
    except CalibrationFileError as exc:
        return CheckResult(name, False, str(exc), f"calibrate: {calibrate}")
    except (UnicodeDecodeError, OSError) as exc:  # a binary or unreadable file: report it, keep the other checks
        reason = "not a text file" if isinstance(exc, UnicodeDecodeError) else (exc.strerror or str(exc))
        return CheckResult(name, False, f"{path}: {reason}, not a calibration file", f"calibrate: {calibrate}")
    detail = f"{path} ({calibration.image_size[0]}x{calibration.image_size[1]}, {calibration.created_utc})"
    problems = quality_problems(calibration)
    if problems:
        return CheckResult(name, False, f"{path}: {'; '.join(problems)}", f"recalibrate: {calibrate}")
    if frame_size is not None and tuple(frame_size) != tuple(calibration.image_size):
        return CheckResult(name, False, f"{path} was made at {calibration.image_size[0]}x{calibration.image_size[1]} "
                           f"but the camera delivers {frame_size[0]}x{frame_size[1]}",
                           f"set the camera back to the calibrated size or recalibrate: {calibrate}")
    recorded = calibration.camera_id
    intrinsics_file = intrinsics_path(directory, prefix, camera)
    if not recorded and intrinsics_file.exists():
        try:
            recorded = load_intrinsics(intrinsics_file, camera=camera).camera_id
        except CalibrationFileError as exc:
            return CheckResult(name, False, str(exc), f"rerun `sslrl calibrate intrinsics --camera {camera}`")
    if device is not None:
        current = camera_identity(device)
        if recorded and current and recorded != current:
            return CheckResult(name, False, f"{path} belongs to camera {recorded}, but {device} is {current}",
                               f"swap the cameras back, or fit this camera: `sslrl calibrate intrinsics --camera "
                               f"{camera}` then {calibrate}")
        detail += f", camera {current or recorded or 'identity not recorded'}"
    from calibration.routine import on_table_height_warning

    warning = on_table_height_warning(calibration)
    if warning is not None:  # not a failure: the on-table gates bound what the reward sees
        return CheckResult(name, False, f"{detail}; {warning}", f"check the tag's mount, then {calibrate}",
                           required=False)
    return CheckResult(name, True, detail)


def check_drift(calibration, frame, tag_point_mm, tolerance_px: float | None = None) -> CheckResult:
    """The tag at a known pose must appear where the calibration projects it (a bumped camera does not)."""
    import numpy as np

    from calibration.tags import TagDetector

    name = f"calibration drift {calibration.camera}"
    tolerance = tolerance_px if tolerance_px is not None else max(4.0, 4.0 * calibration.quality.reprojection_px.rms)
    detection = TagDetector(upsample=2).detect_id(frame, calibration.tag_id)
    if detection is None:
        return CheckResult(name, False, f"tag {calibration.tag_id} not found at the start pose",
                           "make sure the tag faces the camera and is lit, then run doctor again", required=False)
    expected = calibration.model.project(np.asarray(tag_point_mm, float))
    error = float(np.linalg.norm(detection.center_px - expected))
    detail = f"tag {error:.1f} px from where the calibration puts it (tolerance {tolerance:.1f} px)"
    if not np.isfinite(error) or error > tolerance:
        return CheckResult(name, False, detail, "the camera moved or was bumped since calibrating: fix it in place "
                           "and recalibrate")
    return CheckResult(name, True, detail)


# ----------------------------------------------------------------------------------------------- ROS and GPU
def check_fastdds(env: dict[str, str] | None = None) -> list[CheckResult]:
    from ros_nodes.launcher import stack_environment

    shell = dict(os.environ if env is None else env)
    effective = stack_environment(shell)
    results = []
    profile = effective["FASTRTPS_DEFAULT_PROFILES_FILE"]
    origin = "" if "FASTRTPS_DEFAULT_PROFILES_FILE" in shell else " (set by sslrl up; export it for ros2 tools)"
    if not os.access(profile, os.R_OK):
        results.append(CheckResult("Fast DDS profile", False, f"{profile} is not readable",
                                   "unset FASTRTPS_DEFAULT_PROFILES_FILE (sslrl up then uses "
                                   "config/ros/fastdds_localhost.xml) or point it at a readable profile"))
    else:
        results.append(CheckResult("Fast DDS profile", True, profile + origin))
    scope = effective["ROS_AUTOMATIC_DISCOVERY_RANGE"]
    origin = "" if "ROS_AUTOMATIC_DISCOVERY_RANGE" in shell else " (set by sslrl up; export it for ros2 tools)"
    if scope != "LOCALHOST":
        results.append(CheckResult("ROS discovery", False, f"ROS_AUTOMATIC_DISCOVERY_RANGE={scope}",
                                   "export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST (the stack runs on one machine; "
                                   "other ranges let foreign nodes join)"))
    else:
        results.append(CheckResult("ROS discovery", True, "localhost only" + origin))
    return results


def check_gpu() -> CheckResult:
    import torch

    if torch.cuda.is_available():
        return CheckResult("GPU", True, f"{torch.cuda.get_device_name(0)} visible to torch", required=False)
    return CheckResult("GPU", False, f"no CUDA device visible to torch {torch.__version__}; CPU training of a pixel "
                       "SAC agent runs roughly 10x slower (hours instead of minutes per 100k steps)",
                       "on a CUDA host install the CUDA build: `make TORCH_SPEC=torch run`", required=False)


# ----------------------------------------------------------------------------------------------- runs
def robot_checks(port: str | None, cameras: list[str], calibration_dir: Path, camera_seconds: float = 1.0,
                 boot_timeout_s: float = 5.0, drift: bool = False) -> list[CheckResult]:
    results = [check_usb_arm()]
    port = port or default_port()
    results.append(check_port_permissions(port))
    results.append(check_firmware(port, boot_timeout_s))
    camera_results = [check_camera(c, camera_seconds) for c in cameras]
    results += camera_results
    devices = [d for d in (camera_device_path(c) for c in cameras) if d]
    if len(devices) > 1:
        fps = [float(r.detail.split(" at ")[1].split()[0]) for r in camera_results if " at " in r.detail]
        results.append(check_usb_bandwidth(devices, fps))
    from ros_nodes.contract import CAMERAS

    for role, spec, camera_result in zip(CAMERAS, cameras, camera_results, strict=False):
        size = _delivered_size(camera_result)
        results.append(check_calibration(calibration_dir, "robot", role, camera_device_path(spec), size))
    if drift and all(r.ok for r in results[:3]):
        grabs = {role: _device_grab(spec) for role, spec in zip(CAMERAS, cameras, strict=False)}
        results += arm_drift_checks(port, grabs, calibration_dir)
    results += check_fastdds()
    results.append(check_gpu())
    return results


def _delivered_size(result: CheckResult) -> tuple[int, int] | None:
    """(w, h) from a camera check's detail ('640x480 at 30.0 fps' or 'delivers 320x240, not ...')."""
    import re

    match = re.match(r"(?:delivers )?(\d+)x(\d+)", result.detail)
    return (int(match.group(1)), int(match.group(2))) if match else None


TWIN_START_MM = (200.0, 0.0, 130.0)  # the reset's start pose (config/ros/twin.yaml)


def twin_checks(calibration_dir: Path, camera_seconds: float = 1.0) -> list[CheckResult]:
    from ros_nodes.contract import CAMERAS
    from sim_twin.serial_emulator import UArmSerialEmulator

    lock = threading.Lock()
    emulator = UArmSerialEmulator(dialect="4.x", twin_lock=lock).start()
    try:
        results = [CheckResult("uArm (twin serial emulator)", True, f"serving on {emulator.device_path}")]
        results.append(check_port_permissions(emulator.device_path))
        results.append(check_firmware(emulator.device_path))
        for camera in CAMERAS:
            def grab(camera=camera):
                with lock:
                    return emulator.twin.render(camera, *CAMERA_SIZE)

            frames, fps, size = measure_frames(grab, camera_seconds)
            results.append(_twin_render_result(f"camera {camera} (twin render)", frames, fps, size))
        for camera in CAMERAS:
            results.append(check_calibration(calibration_dir, "twin", camera, frame_size=CAMERA_SIZE))
            if results[-1].ok:
                results.append(_twin_drift(calibration_dir, camera, emulator.twin, lock))
    finally:
        emulator.stop()
    results += check_fastdds()
    results.append(check_gpu())
    return results


def arm_drift_checks(port: str, grabs: dict, calibration_dir: Path, prefix: str = "robot",
                     start_mm: tuple[float, float, float] = TWIN_START_MM, speed_mm_per_s: float = 50.0,
                     settle_s: float = 0.5) -> list[CheckResult]:
    """Move the arm to the start pose over its serial port, then check each camera's drift.

    ``grabs``: camera name -> zero-argument function returning a fresh RGB frame (taken after the call).
    """
    import numpy as np

    from calibration.errors import CalibrationFileError
    from calibration.storage import load_calibration
    from uarm.serial_client import SerialArmBackend

    backend = SerialArmBackend(port, reconnect_attempts=1)
    try:
        backend.connect()
        backend.move_to(np.asarray(start_mm, float), speed_mm_per_s)
        time.sleep(settle_s)  # the arm's ringing and the cameras' latency
        tip = backend.position_mm()
    except Exception as exc:  # noqa: BLE001 - any failure to move the arm is this check's finding
        return [CheckResult("calibration drift", False, f"could not move the arm to {start_mm} mm: {exc}",
                            "fix the arm checks above first", required=False)]
    finally:
        backend.close()
    results = []
    for camera, grab in grabs.items():
        try:
            calibration = load_calibration(Path(calibration_dir) / f"{prefix}_{camera}.yaml", camera=camera)
        except CalibrationFileError:
            continue  # the calibration check already failed for this camera
        results.append(check_drift(calibration, grab(), tip + np.asarray(calibration.tag_offset_mm)))
    return results


def _device_grab(spec: str):
    import cv2

    def grab():
        cap = cv2.VideoCapture(_camera_source(spec))
        try:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, CAMERA_SIZE[0])
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, CAMERA_SIZE[1])
            frame = None
            for _ in range(5):  # skip what the driver queued before the arm stopped
                ok, bgr = cap.read()
                frame = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB) if ok else frame
            if frame is None:
                raise RuntimeError(f"camera {spec} delivered no frame")
            return frame
        finally:
            cap.release()

    return grab


def _twin_drift(calibration_dir: Path, camera: str, twin, lock) -> CheckResult:
    import numpy as np

    from calibration.storage import load_calibration

    calibration = load_calibration(Path(calibration_dir) / f"twin_{camera}.yaml", camera=camera)
    with lock:
        twin.move_to(np.array(TWIN_START_MM))
        twin.run_for(0.3 + getattr(twin, "camera_latency_s", lambda c: 0.0)(camera))
        tag = twin.position_mm() + np.asarray(calibration.tag_offset_mm)
        frame = twin.render(camera, *calibration.image_size)
    return check_drift(calibration, frame, tag)


def report(results: list[CheckResult]) -> int:
    for result in results:
        print(result.line(), flush=True)
    failed = [r.name for r in results if r.required and not r.ok]
    if failed:
        print(f"doctor: {len(failed)} required check(s) failed: {', '.join(failed)}", flush=True)
        return 1
    warnings = sum(not r.ok for r in results)
    print(f"doctor: all required checks passed ({warnings} warning(s))", flush=True)
    return 0


# ----------------------------------------------------------------------------------------------- udev rules
def _udev_properties(device: str) -> dict[str, str]:
    """udev properties of a /dev node from the udev database (/run/udev/data), empty when unknown."""
    try:
        st = os.stat(device)
        major, minor = os.major(st.st_rdev), os.minor(st.st_rdev)
        lines = Path(f"/run/udev/data/c{major}:{minor}").read_text().splitlines()
    except OSError:
        return {}
    return dict(line[2:].split("=", 1) for line in lines if line.startswith("E:") and "=" in line)


def udev_rules(video_root: Path = Path("/sys/class/video4linux")) -> str:
    roles = ["cam_top", "cam_front"]
    lines = [
        "# sslrl: stable names for the uArm and the cameras.",
        "# Install: sudo cp THIS_FILE /etc/udev/rules.d/99-sslrl.rules && sudo udevadm control --reload "
        "&& sudo udevadm trigger",
        "# Then set the parameters to the names: uarm_driver.port=/dev/uarm, top_camera.device=/dev/cam_top, "
        "front_camera.device=/dev/cam_front (config/ros/robot.yaml or --set).",
        f'SUBSYSTEM=="tty", ATTRS{{idVendor}}=="{UARM_VID}", ATTRS{{idProduct}}=="{UARM_PID}", SYMLINK+="uarm", '
        'MODE="0660", GROUP="dialout"',
    ]
    nodes = sorted(video_root.glob("video*"), key=lambda p: int(p.name[5:]) if p.name[5:].isdigit() else 0)
    capture = []
    for node in nodes:
        index_file = node / "index"  # index 0 is the capture node; others are metadata nodes of the same camera
        if index_file.exists() and index_file.read_text().strip() != "0":
            continue
        capture.append(node)
    if not capture:
        lines.append("# no cameras under /sys/class/video4linux: plug them in and run this again; a rule by USB "
                     "path looks like:")
        lines.append('# SUBSYSTEM=="video4linux", ENV{ID_PATH}=="pci-0000:00:14.0-usb-0:1:1.0", '
                     'ATTR{index}=="0", SYMLINK+="cam_top"')
    for node, role in zip(capture, roles + [f"cam_{i}" for i in range(2, len(capture))], strict=False):
        props = _udev_properties(f"/dev/{node.name}")
        name_file = node / "name"
        label = name_file.read_text().strip() if name_file.exists() else node.name
        lines.append(f"# /dev/{node.name}: {label}")
        serial = props.get("ID_SERIAL_SHORT")
        if serial and props.get("ID_VENDOR_ID") and props.get("ID_MODEL_ID"):
            lines.append(f'SUBSYSTEM=="video4linux", ATTRS{{idVendor}}=="{props["ID_VENDOR_ID"]}", '
                         f'ATTRS{{idProduct}}=="{props["ID_MODEL_ID"]}", ATTRS{{serial}}=="{serial}", '
                         f'ATTR{{index}}=="0", SYMLINK+="{role}"')
        elif props.get("ID_PATH"):
            lines.append(f'SUBSYSTEM=="video4linux", ENV{{ID_PATH}}=="{props["ID_PATH"]}", ATTR{{index}}=="0", '
                         f'SYMLINK+="{role}"  # by USB port: keep the camera in this socket')
        else:
            real = os.path.realpath(node / "device")
            lines.append(f'SUBSYSTEM=="video4linux", KERNELS=="{Path(real).name}", ATTR{{index}}=="0", '
                         f'SYMLINK+="{role}"  # by USB port (no udev data): keep the camera in this socket')
    return "\n".join(lines) + "\n"
