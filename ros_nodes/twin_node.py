"""The MuJoCo twin standing where the hardware stands: both cameras' topics and the uArm driver's topics and
services, with the same names, types and QoS (nav2's loopback-simulator idea, with the stepping in plain
classes). One thread owns MuJoCo: it steps physics (in real time by default), renders and publishes frames.
"""

from __future__ import annotations

import sys
import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
from rclpy.time import Time

from ros_nodes import contract
from ros_nodes.arm_node import ArmNode
from ros_nodes.compressed_images import JpegPublisher, jpeg_quality_setting, jpeg_rate_setting
from ros_nodes.images import to_msg
from ros_nodes.node_main import run_node
from ros_nodes.params import declare_settings, mm
from sim_twin import TwinConfig, UArmTwin, UnreachableError
from sim_twin.realism import RealismConfig
from sslrl_core.settings import setting
from uarm.backend import ArmError, ArmRefused, MoveInterrupted
from uarm.safety import SafetyGeometry

_PHYSICS_CHUNK_S = 0.01
_MAX_CATCH_UP_S = 0.25  # the most simulated time one tick adds to catch up with the wall clock


@dataclass(frozen=True)
class TwinRealismSettings:
    """The twin's imperfections (both twin nodes)."""

    realism: bool = setting(False, help="the realistic twin: lens distortion, sensor noise, blur, exposure, camera "
                            "latency, arm position error and backlash, random light and cube hue", flag=None)
    seed: int = setting(0, help="seed of the twin's random draws (the realism's)", flag=None)
    webcam: bool = setting(False, help="with realism: the webcam profile (lens blur, demosaicing, shot noise, "
                           "vignetting, auto-exposure, mains flicker, MJPG blocking, dropped frames)", flag=None)


@dataclass(frozen=True)
class TwinCameraSettings:
    """The twin's cameras and world (both twin nodes), with units and bounds."""

    real_time: bool = setting(True, help="step physics in real time (false: as fast as possible)", flag=None)
    raw_rate_hz: float = setting(5.0, help="raw frames per second per camera (0: off)", unit="Hz", low=0,
                                 flag=None)
    small_rate_hz: float = setting(10.0, help="small frames per second per camera", unit="Hz", low=0,
                                   low_open=True, flag=None)
    small_size: int = setting(100, help="side of the learner's square frames", unit="px", low=16, flag=None)
    jpeg_quality: int = jpeg_quality_setting()
    jpeg_rate_hz: float = jpeg_rate_setting(5.0, note="; the raw frames' JPEG, so at most raw_rate_hz")
    raw_width: int = setting(640, help="native width", unit="px", low=16, flag=None)
    raw_height: int = setting(480, help="native height", unit="px", low=16, flag=None)
    # 70 mm beside the arm's line: at (0.23, 0) the home pose's tool tag hides part of the cube in the top view, and
    # the target node rightly refuses it ("the arm may be covering the cube") until the arm moves away.
    cube_xy_m: list[float] = setting(default_factory=lambda: [0.23, 0.07], length=2, unit="m",
                                     help="where the cube rests at start (x, y)", flag=None)


def build_twin(node, geometry: SafetyGeometry, **config) -> UArmTwin:
    """The twin both twin nodes stand up: its table at the safety geometry's height, and with ``realism`` on
    the webcam and arm imperfections of ``sim_twin.realism`` (lens, noise, latency, arm error...), drawn from
    ``seed``."""
    p, _ = declare_settings(node, TwinRealismSettings)
    realism = (RealismConfig.webcam() if p["webcam"] else RealismConfig()) if p["realism"] else None
    twin_config = TwinConfig(fast_render=True, table_height_mm=geometry.table_z_m * 1000.0, realism=realism,
                             **config)
    twin = UArmTwin(twin_config, seed=p["seed"])
    if realism is not None:
        latency = ", ".join(f"{c} {twin.camera_latency_s(c) * 1000.0:.0f} ms" for c in twin.camera_names)
        node.get_logger().info(f"realistic twin (seed {p['seed']}): camera latency {latency}")
    return twin


class SimWallClock:
    """Which wall-clock moment (ns, the stamps' clock) a simulated time was current at, from (sim, wall) pairs
    the physics thread records. On a loaded machine the twin runs slower than real time (rendering a realistic
    640x480 frame costs ~0.2 s), so "now minus the latency" would stamp a frame later than what it shows."""

    def __init__(self, span: int = 512) -> None:
        self._pairs: deque[tuple[float, int]] = deque(maxlen=span)

    def record(self, sim_s: float, wall_ns: int) -> None:
        if self._pairs and sim_s < self._pairs[-1][0]:
            self._pairs.clear()  # the twin was reset: its time starts again
        self._pairs.append((float(sim_s), int(wall_ns)))

    def wall_ns_at(self, sim_s: float) -> int:
        """The wall time when the simulation was at ``sim_s``: interpolated between the recorded pairs; before
        the first one it keeps the first pair's offset, after the last one the last's (at least one pair
        recorded)."""
        sims = np.array([p[0] for p in self._pairs])
        walls = np.array([p[1] for p in self._pairs], dtype=np.float64)
        if sim_s <= sims[0]:
            return int(walls[0] - (sims[0] - sim_s) * 1e9)
        if sim_s >= sims[-1]:
            return int(walls[-1] + (sim_s - sims[-1]) * 1e9)
        return int(np.interp(sim_s, sims, walls))


class TwinWorld:
    """The twin plus the thread that advances it; everything else talks to the twin through ``lock``."""

    def __init__(self, twin: UArmTwin, real_time: bool = True, step_physics: bool = True,
                 wall_clock_ns=time.time_ns) -> None:
        self.twin = twin
        self.wall_clock_ns = wall_clock_ns  # the stamps' clock (the nodes' ROS time is the system time)
        self.real_time = real_time
        self.step_physics = step_physics  # False when another thread (the serial emulator) steps the twin
        self.lock = threading.Lock()
        self.moving = threading.Event()
        self.render_requests: list[str] = []
        self._stop = threading.Event()
        self.wake = threading.Event()  # set to run the next tick at once (frames wanted after a move)
        self.arrived = threading.Event()  # set by this thread when the move in progress has finished
        self.clock = SimWallClock()

    def run(self, on_tick) -> None:
        """Physics loop. Idle: real-time pace. Moving in fast mode: as fast as the CPU allows."""
        try:
            self._loop(on_tick)
        finally:
            with self.lock:
                self.twin.close()  # its renderers' GL contexts are this thread's: freed here, not by the GC

    def _loop(self, on_tick) -> None:
        next_wall = time.monotonic()
        chunk = _PHYSICS_CHUNK_S
        while not self._stop.is_set():
            if self.step_physics:
                with self.lock:
                    self.twin.run_for(chunk)
                    if self.moving.is_set() and not self.twin.is_moving():
                        self.moving.clear()
                        self.arrived.set()
            with self.lock:
                self.clock.record(self.twin.time_s, self.wall_clock_ns())
            on_tick()
            next_wall += chunk
            chunk = _PHYSICS_CHUNK_S
            if self.real_time or not self.moving.is_set():
                now = time.monotonic()
                behind = now - next_wall
                if behind <= 0:
                    if self.wake.wait(-behind):
                        self.wake.clear()
                        next_wall = time.monotonic()  # woken early: restart the real-time schedule
                else:
                    # A render took longer than a tick: the next tick simulates the time lost too (up to
                    # _MAX_CATCH_UP_S, never a burst of ticks), so simulated time keeps to the wall clock. Without
                    # it a realistic twin rendering 640x480 frames ran at a few % of real time, and a frame,
                    # which shows the state its camera latency (in simulated time) back, was stamped seconds old.
                    if behind > _MAX_CATCH_UP_S:
                        next_wall, behind = now - _MAX_CATCH_UP_S, _MAX_CATCH_UP_S
                    chunk += behind
            else:
                next_wall = time.monotonic()

    def exposure_stamp_ns(self, camera: str) -> int:
        """(Lock held.) The stamp of a frame rendered now: the wall time at which the oldest state it may show
        (its latency, jitter and half exposure back in simulated time) was current, so that a frame stamped after
        a moment shows nothing from before it, however fast the simulation runs against the wall clock."""
        twin = self.twin
        self.clock.record(twin.time_s, self.wall_clock_ns())
        return self.clock.wall_ns_at(twin.time_s - twin.max_frame_age_s(camera))

    def stop(self) -> None:
        self._stop.set()
        self.wake.set()


class TwinArmBackend:
    """``ArmBackend`` over the twin world: moves are started here and completed by the physics thread."""

    def __init__(self, world: TwinWorld, move_timeout_s: float = 15.0) -> None:
        self.world = world
        self.move_timeout_s = move_timeout_s
        self._interrupted = threading.Event()

    def connect(self) -> None:
        pass

    def close(self) -> None:
        with self.world.lock:
            self.world.twin.set_pump(False)
            self.world.twin.stop()

    def is_reachable(self, xyz_mm: np.ndarray) -> bool:
        with self.world.lock:
            return self.world.twin.is_reachable(xyz_mm)

    def move_to(self, xyz_mm: np.ndarray, speed_mm_per_s: float) -> np.ndarray:
        self._interrupted.clear()
        with self.world.lock:
            try:
                self.world.twin.begin_move(xyz_mm, speed_mm_per_s)
            except UnreachableError as exc:
                raise ArmRefused(str(exc)) from exc
            self.world.arrived.clear()
            self.world.moving.set()
        self.world.wake.set()
        if not self.world.arrived.wait(self.move_timeout_s) and not self._interrupted.is_set():
            raise ArmError(f"move to {np.round(xyz_mm, 1).tolist()} mm did not finish in {self.move_timeout_s} s")
        if self._interrupted.is_set():
            raise MoveInterrupted(f"move to {np.round(xyz_mm, 1).tolist()} mm stopped", self.position_mm())
        return self.position_mm()

    def position_mm(self) -> np.ndarray:
        with self.world.lock:
            return self.world.twin.position_mm()

    def set_pump(self, on: bool) -> None:
        with self.world.lock:
            self.world.twin.set_pump(on)

    def pump_status(self) -> int:
        with self.world.lock:
            return int(self.world.twin.pump_status())

    def stop(self) -> None:
        self._interrupted.set()  # first, so a waiting move_to reports the interruption
        with self.world.lock:
            self.world.twin.stop()
        self.world.moving.clear()
        self.world.arrived.set()

    def health(self) -> dict[str, str]:
        return {"connected": "true", "backend": "twin", "real_time": str(self.world.real_time).lower()}


class TwinCameras:
    """Both cameras' raw and small streams, rendered in the world's thread and published by a node."""

    def __init__(self, node, world: TwinWorld, geometry: SafetyGeometry, settings: dict | None = None) -> None:
        """``settings``: the node's ``TwinCameraSettings`` when it declared them already."""
        self.node = node
        self.world = world
        p = settings if settings is not None else declare_settings(node, TwinCameraSettings)[0]
        world.real_time = p["real_time"]
        self.raw_rate_hz, self.small_rate_hz, self.small_size = p["raw_rate_hz"], p["small_rate_hz"], p["small_size"]
        self.raw_width, self.raw_height = p["raw_width"], p["raw_height"]
        cube_xy = mm(p["cube_xy_m"])
        start = geometry.home_m() * 1000.0  # the start pose of the safety geometry (`sslrl home`)
        with world.lock:
            world.twin.reset(home_mm=tuple(start), cube_xy_mm=tuple(cube_xy))
        self.raw_pubs = {c: node.create_publisher(contract.image_raw(c).type, contract.image_raw(c).name,
                                                  contract.image_raw(c).qos_pub) for c in contract.CAMERAS}
        self.small_pubs = {c: node.create_publisher(contract.image_small(c).type, contract.image_small(c).name,
                                                    contract.image_small(c).qos_pub) for c in contract.CAMERAS}
        self.jpeg = {c: JpegPublisher(node, c, p["jpeg_quality"], p["jpeg_rate_hz"]) for c in contract.CAMERAS}
        self._next_raw = 0.0
        self._next_small = 0.0
        self.small_now = threading.Event()
        self._thread = threading.Thread(target=world.run, args=(self._on_tick,), name="twin-world", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _on_tick(self) -> None:
        """World thread: render and publish what is due (MuJoCo's GL context lives in this thread)."""
        now = time.monotonic()
        if self.small_now.is_set() or now >= self._next_small:
            self.small_now.clear()
            self._next_small = now + 1.0 / self.small_rate_hz
            self._publish_frames(self.small_pubs, self.small_size, self.small_size)
        # Fast mode: no raw frames mid-move (they would show the arm in motion, and their rendering, costly on
        # the realistic twin, would hold the physics back until the watchdog stops the move).
        fast_move = not self.world.real_time and self.world.moving.is_set()
        if self.raw_rate_hz > 0 and now >= self._next_raw and not fast_move:
            self._next_raw = now + 1.0 / self.raw_rate_hz
            self._publish_frames(self.raw_pubs, self.raw_width, self.raw_height, jpeg=True)

    def _publish_frames(self, pubs, width: int, height: int, jpeg: bool = False) -> None:
        with self.world.lock:
            # Stamped when it was exposed, as the camera node stamps with its measured latency_s subtracted.
            due = [c for c in pubs if not self.world.twin.drops_frame(c)]  # a webcam drops some frames
            stamps = {c: self.world.exposure_stamp_ns(c) for c in due}
            frames = {c: self.world.twin.render(c, width, height) for c in due}
        for camera, frame in frames.items():
            stamp = Time(nanoseconds=stamps[camera]).to_msg()
            pubs[camera].publish(to_msg(frame, stamp, f"{camera}_camera"))
            if jpeg:
                self.jpeg[camera].offer(frame, stamp, f"{camera}_camera")

    def stop(self) -> None:
        self.world.stop()
        self._thread.join(timeout=5.0)


class TwinNode(ArmNode):
    """The driver's topics and services (``ArmNode`` on the twin) plus both cameras' streams."""

    def __init__(self, **kwargs) -> None:
        self.world: TwinWorld | None = None
        super().__init__(self._backend, node_name="twin", **kwargs)
        self.cameras = TwinCameras(self, self.world, self.geometry, self._camera_settings)
        self.cameras.start()

    def _backend(self, node) -> TwinArmBackend:
        """Built once the safety geometry is read: the twin's table stands at its height. The cameras' settings
        are read here too, so a bad one stops the node before the arm's threads start."""
        self._camera_settings = declare_settings(node, TwinCameraSettings)[0]
        self.world = TwinWorld(build_twin(node, self.geometry), real_time=True)
        return TwinArmBackend(self.world)

    def after_command(self, cmd) -> None:
        if cmd.kind in ("move", "goal"):
            self.cameras.small_now.set()  # the learner waits for frames after the pose: render them at once
            self.world.wake.set()

    def shutdown(self) -> None:
        super().shutdown()
        if getattr(self, "cameras", None) is not None:
            self.cameras.stop()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(TwinNode, args))


if __name__ == "__main__":
    main()
