"""`UArmTwin`: the MuJoCo twin behind the firmware's vocabulary (mm, robot frame, firmware angles).

Moves go through inverse kinematics and the firmware's reachability rules to joint position servos along a
joint-interpolated, speed-limited trajectory (the firmware's G0). All readouts come from the physics state.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import mujoco
import numpy as np

from calibration.camera_model import LensDistortion
from sim_twin.config import TwinConfig
from sim_twin.model import CAMERA_NAMES, MAX_RENDER_SIZE, build_mjcf
from sim_twin.projection import camera_matrix_from_data, intrinsic_matrix, project_points
from sim_twin.realism import ArmReportError, CameraRealism, move_duration_s, shifted_hue_rgba
from sim_twin.suction import SuctionCup
from uarm.kinematics import check_reachable, forward_kinematics, is_reachable

ARM_JOINTS = ("base_yaw", "shoulder", "elbow", "wrist_pitch")
ARM_SERVOS = ("base_yaw_servo", "shoulder_servo", "elbow_servo", "wrist_servo")
_ARRIVAL_TOLERANCE_MM = 0.3
_SETTLE_TIMEOUT_S = 2.0
_CUBE_PARKING_M = np.array([0.0, 0.6, -0.5])  # under the table, out of every camera's view


def firmware_to_joint_rad(angles_deg: np.ndarray) -> np.ndarray:
    """Firmware (B, L, R) -> MuJoCo joint angles (base_yaw, shoulder, elbow, wrist_pitch) in radians."""
    base, lower, upper = (float(v) for v in angles_deg)
    return np.radians([base - 90.0, lower, -(lower + upper), upper])


def joint_rad_to_firmware(qpos: np.ndarray) -> np.ndarray:
    base, shoulder, elbow = np.degrees(np.asarray(qpos[:3], dtype=float))
    return np.array([base + 90.0, shoulder, -elbow - shoulder])


@dataclass
class _Trajectory:
    """Joint-space interpolation in firmware angles from start to end over [t0, t0 + duration]."""

    start_deg: np.ndarray
    end_deg: np.ndarray
    target_mm: np.ndarray
    t0: float
    duration: float

    def at(self, t: float) -> np.ndarray:
        s = 1.0 if self.duration <= 0 else min(max((t - self.t0) / self.duration, 0.0), 1.0)
        s = s * s * (3.0 - 2.0 * s)  # smooth start and stop, as the planner's acceleration ramps
        return self.start_deg + s * (self.end_deg - self.start_deg)

    def finished(self, t: float) -> bool:
        return t >= self.t0 + self.duration


class UArmTwin:
    """A simulated uArm Swift Pro with suction cup, a cube on a table and two fixed cameras."""

    camera_names: tuple[str, ...] = CAMERA_NAMES

    def __init__(self, config: TwinConfig | None = None, seed: int | None = None) -> None:
        self.config = config or TwinConfig()
        rng = np.random.default_rng(seed) if self.config.randomization is not None else None
        xml, assets = build_mjcf(self.config, rng)
        self.model = mujoco.MjModel.from_xml_string(xml, assets)
        self.data = mujoco.MjData(self.model)
        self.suction = SuctionCup(self.model, self.data)
        self._joint_qpos = np.array([self.model.joint(n).qposadr[0] for n in ARM_JOINTS])
        self._joint_dof = np.array([self.model.joint(n).dofadr[0] for n in ARM_JOINTS])
        self._servos = np.array([self.model.actuator(n).id for n in ARM_SERVOS])
        cube_joint = self.model.joint("cube_free")
        self._cube_qpos = int(cube_joint.qposadr[0])
        self._cube_dof = int(cube_joint.dofadr[0])
        self._cube_body = self.model.body("cube").id
        self._cube_geom = self.model.geom("cube_geom").id
        self._tip_site = self.model.site("tool_tip").id
        self._tag_site = self.model.site("tag_centre").id
        self._base_light_diffuse = self.model.light_diffuse.copy()
        self._base_headlight = (
            self.model.vis.headlight.ambient.copy(),
            self.model.vis.headlight.diffuse.copy(),
        )
        self._renderers: dict[tuple[int, int], mujoco.Renderer] = {}
        self._cube_hidden = False
        self._trajectory: _Trajectory | None = None
        self._setup_realism(seed)
        self.reset(home_mm=(200.0, 0.0, 150.0))

    def _setup_realism(self, seed: int | None) -> None:
        realism = self.config.realism
        self._arm_error: ArmReportError | None = None
        self._camera_realism: dict[str, CameraRealism] = {}
        self._history: deque[tuple[float, np.ndarray]] = deque(maxlen=64)  # (time, qpos) per control tick
        if realism is None:
            return
        rng = np.random.default_rng([0x5EA1, 0 if seed is None else seed])
        self._realism_rng = rng
        self._arm_error = ArmReportError(realism, rng)
        for index, name in enumerate(self.camera_names):
            native = intrinsic_matrix(self.model, name, 640, 480)
            effects = np.random.default_rng([0x3EBC, 0 if seed is None else seed, index])  # the webcam effects'
            self._camera_realism[name] = CameraRealism(realism, rng, native, effects)
        self._base_light_diffuse *= rng.uniform(*realism.light_scale)
        self.set_light_scale(1.0)
        cube_material = self.model.geom_matid[self._cube_geom]
        hue = rng.uniform(-realism.cube_hue_deg, realism.cube_hue_deg)
        if cube_material >= 0:
            self.model.mat_rgba[cube_material] = shifted_hue_rgba(self.model.mat_rgba[cube_material], hue)
        else:
            self.model.geom_rgba[self._cube_geom] = shifted_hue_rgba(self.model.geom_rgba[self._cube_geom], hue)

    # ---------------------------------------------------------------- state
    def reset(
        self,
        home_mm: tuple[float, float, float] = (200.0, 0.0, 150.0),
        cube_xy_mm: tuple[float, float] = (230.0, 0.0),
    ) -> None:
        """Fresh physics: arm teleported to `home_mm`, pump off, cube resting at `cube_xy_mm`."""
        mujoco.mj_resetData(self.model, self.data)
        self.suction.release()
        self.teleport_to(home_mm)
        if self._cube_hidden:
            self._park_cube()
        else:
            self.place_cube(*cube_xy_mm)

    def teleport_to(self, xyz_mm: tuple[float, float, float] | np.ndarray) -> None:
        """Put the arm at a target instantly (for resets of the simulation, not a motion)."""
        angles = check_reachable(np.asarray(xyz_mm, float), self.config.firmware, self.config.geometry)
        q = firmware_to_joint_rad(angles)
        self.data.qpos[self._joint_qpos] = q
        self.data.qvel[self._joint_dof] = 0.0
        self.data.ctrl[self._servos] = q
        self._trajectory = _Trajectory(angles, angles, np.asarray(xyz_mm, float), self.data.time, 0.0)
        mujoco.mj_forward(self.model, self.data)

    @property
    def time_s(self) -> float:
        return float(self.data.time)

    @property
    def cube_size_mm(self) -> float:
        return self.config.cube_size_mm

    @property
    def table_height_mm(self) -> float:
        return self.config.table_height_mm

    # ---------------------------------------------------------------- motion
    def is_reachable(self, xyz_mm: np.ndarray | tuple[float, float, float]) -> bool:
        return is_reachable(np.asarray(xyz_mm, float), self.config.firmware, self.config.geometry)

    def commanded_angles_deg(self) -> np.ndarray:
        assert self._trajectory is not None
        return self._trajectory.at(self.time_s)

    def commanded_target_mm(self) -> np.ndarray:
        """The last accepted target (what firmware 3.x answers to P2220)."""
        assert self._trajectory is not None
        return self._trajectory.target_mm.copy()

    def begin_move(
        self, xyz_mm: np.ndarray | tuple[float, float, float], speed_mm_per_s: float = 100.0
    ) -> float:
        """Start a move without waiting; returns its planned duration in s. Raises UnreachableError."""
        target = np.asarray(xyz_mm, dtype=float)
        end = check_reachable(target, self.config.firmware, self.config.geometry)
        if not math.isfinite(speed_mm_per_s) or speed_mm_per_s <= 0:
            raise ValueError(f"speed must be a positive number of mm/s, got {speed_mm_per_s}")
        speed = min(speed_mm_per_s, self.config.max_speed_mm_per_s)
        start = self.commanded_angles_deg()
        here = forward_kinematics(start, self.config.geometry)
        distance = float(np.linalg.norm(target - here))
        if self.config.realism is None:
            duration = distance / speed
        else:
            duration = move_duration_s(distance, speed, self.config.realism.acceleration_mm_s2)
        if self._arm_error is not None:
            self._arm_error.on_move(here, target)
        self._trajectory = _Trajectory(start, end, target, self.time_s, duration)
        return duration

    def is_moving(self) -> bool:
        """Trajectory running, or the servos still closing in on its end (not when blocked by contact)."""
        if self._trajectory is None:
            return False
        if not self._trajectory.finished(self.time_s):
            return True
        off_target = np.linalg.norm(self.position_mm() - self._trajectory.target_mm) >= _ARRIVAL_TOLERANCE_MM
        return bool(off_target and np.abs(self.data.qvel[self._joint_dof]).max() > 1e-3)

    def move_to(self, xyz_mm: np.ndarray | tuple[float, float, float], speed_mm_per_s: float = 100.0) -> None:
        """Move and block (in simulated time) until the tip is at the target or a timeout passes."""
        duration = self.begin_move(xyz_mm, speed_mm_per_s)
        deadline = self.time_s + duration + _SETTLE_TIMEOUT_S
        period = self.config.control_period_steps
        while self.time_s < deadline:
            self.step(period)
            if not self.is_moving():
                return

    def stop(self) -> None:
        """Quick stop where the arm is now (firmware M2000 / feed hold)."""
        here = self.joint_angles_deg()
        self._trajectory = _Trajectory(
            here, here, forward_kinematics(here, self.config.geometry), self.time_s, 0.0
        )

    def step(self, n_physics_steps: int = 1) -> None:
        """Advance physics; servo targets and the suction grip update every control period."""
        period = self.config.control_period_steps
        remaining = int(n_physics_steps)
        while remaining > 0:
            self._control_tick()
            chunk = min(period, remaining)
            mujoco.mj_step(self.model, self.data, nstep=chunk)
            remaining -= chunk

    def _control_tick(self) -> None:
        if self._camera_realism:
            self._history.append((self.time_s, self.data.qpos.copy()))
        self.data.ctrl[self._servos] = firmware_to_joint_rad(self.commanded_angles_deg())
        self.suction.update()
        if self._cube_hidden:
            self.data.qvel[self._cube_dof : self._cube_dof + 6] = 0.0

    def run_for(self, seconds: float) -> None:
        self.step(max(1, round(seconds / self.model.opt.timestep)))

    # ---------------------------------------------------------------- readouts
    def position_mm(self) -> np.ndarray:
        """The suction-cup tip as the arm reports it: the physics state, plus the arm's report error when
        the twin is realistic (``true_position_mm`` is the physics alone)."""
        if self._arm_error is None:
            return self.true_position_mm()
        return self.true_position_mm() + self._arm_error.error_mm()

    tool_position_mm = position_mm

    def true_position_mm(self) -> np.ndarray:
        """Suction-cup tip in the robot frame, from the physics state."""
        return self.data.site_xpos[self._tip_site] * 1000.0

    def arm_error_mm(self) -> np.ndarray:
        """Reported minus true tool position (zero on the ideal twin)."""
        return np.zeros(3) if self._arm_error is None else self._arm_error.error_mm()

    def joint_angles_deg(self) -> np.ndarray:
        """Measured firmware angles (B, L, R) in degrees."""
        return joint_rad_to_firmware(self.data.qpos[self._joint_qpos])

    def tag_center_mm(self) -> np.ndarray:
        return self.data.site_xpos[self._tag_site] * 1000.0

    def cube_position_mm(self) -> np.ndarray:
        return self.data.xpos[self._cube_body] * 1000.0

    def cube_quaternion(self) -> np.ndarray:
        return self.data.xquat[self._cube_body].copy()

    def cube_speed(self) -> tuple[float, float]:
        """(linear mm/s, angular rad/s) of the cube."""
        vel = self.data.qvel[self._cube_dof : self._cube_dof + 6]
        return float(np.linalg.norm(vel[:3]) * 1000.0), float(np.linalg.norm(vel[3:]))

    # ---------------------------------------------------------------- suction
    def set_pump(self, on: bool) -> None:
        self.suction.pump_on = bool(on)
        self.suction.update()

    def pump_status(self) -> int:
        """Firmware codes: 0 off, 1 working with nothing held, 2 holding an object."""
        return self.suction.status()

    def tip_switch(self) -> bool:
        return self.suction.tip_switch()

    # ---------------------------------------------------------------- scene control
    def place_cube(self, x_mm: float, y_mm: float, yaw_deg: float = 0.0) -> None:
        """Cube resting flat on the table at (x, y), rotated by yaw about z."""
        self.suction.release()
        self._cube_hidden = False
        self.model.geom_contype[self._cube_geom] = 1
        self.model.geom_conaffinity[self._cube_geom] = 1
        self.model.body_gravcomp[self._cube_body] = 0.0
        self.model.geom_rgba[self._cube_geom, 3] = 1.0
        z = (self.table_height_mm + self.cube_size_mm / 2.0) / 1000.0
        half_yaw = math.radians(yaw_deg) / 2.0
        qpos = self.data.qpos[self._cube_qpos : self._cube_qpos + 7]
        qpos[:3] = (x_mm / 1000.0, y_mm / 1000.0, z)
        qpos[3:] = (math.cos(half_yaw), 0.0, 0.0, math.sin(half_yaw))
        self.data.qvel[self._cube_dof : self._cube_dof + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def hide_cube(self) -> None:
        """Remove the cube from the scene (parked out of view, without collisions or gravity)."""
        self.suction.release()
        self._cube_hidden = True
        self._park_cube()

    def _park_cube(self) -> None:
        self.model.geom_contype[self._cube_geom] = 0
        self.model.geom_conaffinity[self._cube_geom] = 0
        self.model.body_gravcomp[self._cube_body] = 1.0
        self.model.geom_rgba[self._cube_geom, 3] = 0.0
        qpos = self.data.qpos[self._cube_qpos : self._cube_qpos + 7]
        qpos[:3] = _CUBE_PARKING_M
        qpos[3:] = (1.0, 0.0, 0.0, 0.0)
        self.data.qvel[self._cube_dof : self._cube_dof + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def show_cube(self, x_mm: float = 230.0, y_mm: float = 0.0, yaw_deg: float = 0.0) -> None:
        self.place_cube(x_mm, y_mm, yaw_deg)

    @property
    def cube_visible(self) -> bool:
        return not self._cube_hidden

    def set_light_scale(self, factor: float) -> None:
        """Scale every light relative to the built scene (1.3 = 30% brighter)."""
        if not math.isfinite(factor) or factor < 0:
            raise ValueError(f"light scale must be a finite number >= 0, got {factor}")
        self.model.light_diffuse[:] = self._base_light_diffuse * factor
        self.model.vis.headlight.ambient[:] = self._base_headlight[0] * factor
        self.model.vis.headlight.diffuse[:] = self._base_headlight[1] * factor

    def settle(self, max_seconds: float = 2.0) -> bool:
        """Step until the cube has rested for 0.1 s (True) or max_seconds passed (False)."""
        deadline = self.time_s + max_seconds
        still_since: float | None = None
        while self.time_s < deadline:
            self.step(self.config.control_period_steps)
            linear, angular = self.cube_speed()
            if linear < 2.0 and angular < 0.05:
                still_since = self.time_s if still_since is None else still_since
                if self.time_s - still_since >= 0.1:
                    return True
            else:
                still_since = None
        return False

    # ---------------------------------------------------------------- cameras
    def render(self, camera: str, width: int = 640, height: int = 480) -> np.ndarray:
        """HxWx3 uint8 RGB image of a named camera; any size shows the same field of view."""
        if camera not in self.camera_names:
            raise ValueError(f"unknown camera {camera!r}; the twin has {self.camera_names}")
        if not (1 <= width <= MAX_RENDER_SIZE[0] and 1 <= height <= MAX_RENDER_SIZE[1]):
            raise ValueError(
                f"render size {width}x{height} outside 1x1..{MAX_RENDER_SIZE[0]}x{MAX_RENDER_SIZE[1]}"
            )
        renderer = self._renderers.get((width, height))
        if renderer is None:
            renderer = mujoco.Renderer(self.model, height, width)
            self._renderers[(width, height)] = renderer
        realism = self._camera_realism.get(camera)
        if realism is None:
            renderer.update_scene(self.data, camera=camera)
            return renderer.render()
        # The middle of the exposure of the frame delivered now was a latency ago: render the states over it.
        exposed = self.time_s - realism.frame_delay_s()
        states = [self._state_at(exposed + dt) for dt in realism.sample_offsets_s()]
        if all(np.array_equal(states[0], q) for q in states[1:]):
            states = states[:1]  # nothing moved during the exposure: one rendering is the blurred one
        images = [self._render_state(renderer, camera, q) for q in states]
        image = images[0] if len(images) == 1 else np.mean(images, axis=0).astype(np.uint8)
        return realism.process(image, intrinsic_matrix(self.model, camera, width, height), exposed)

    def _state_at(self, time_s: float) -> np.ndarray:
        """qpos at time_s: the recorded state (one per control tick, and now) nearest to it in time, so a
        frame shows the arm neither earlier nor later than its latency says, on average."""
        best_t, best = self.time_s, self.data.qpos
        for t, qpos in self._history:
            if abs(t - time_s) < abs(best_t - time_s):
                best_t, best = t, qpos
        return best.copy()

    def _render_state(self, renderer: mujoco.Renderer, camera: str, past: np.ndarray) -> np.ndarray:
        """Render the scene with the given qpos, then restore the present one."""
        if np.array_equal(past, self.data.qpos):
            renderer.update_scene(self.data, camera=camera)
            return renderer.render()
        now = self.data.qpos.copy()
        self.data.qpos[:] = past
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        try:
            renderer.update_scene(self.data, camera=camera)
            return renderer.render()
        finally:
            self.data.qpos[:] = now
            mujoco.mj_kinematics(self.model, self.data)
            mujoco.mj_camlight(self.model, self.data)

    def camera_lens(self, camera: str, width: int = 640, height: int = 480) -> LensDistortion | None:
        """The ground-truth lens of a camera (None on the ideal twin: a pinhole)."""
        realism = self._camera_realism.get(camera)
        return None if realism is None else realism.lens(intrinsic_matrix(self.model, camera, width, height))

    def drops_frame(self, camera: str) -> bool:
        """Whether the camera drops the frame due now (the webcam profile's ``drop_rate``; never otherwise)."""
        realism = self._camera_realism.get(camera)
        return realism is not None and realism.drops_frame()

    def camera_latency_s(self, camera: str) -> float:
        realism = self._camera_realism.get(camera)
        return 0.0 if realism is None else realism.latency_s

    def max_frame_age_s(self, camera: str | None = None) -> float:
        """How far in the past a frame rendered now may show the scene (its latency, jitter and half exposure,
        plus one control tick of state history); of the slowest camera when none is named. 0 on the ideal twin."""
        cameras = self.camera_names if camera is None else (camera,)
        ages = [self._camera_realism[c].max_frame_age_s() for c in cameras if c in self._camera_realism]
        tick = self.config.control_period_steps * self.model.opt.timestep
        return max(ages) + tick if ages else 0.0

    def wait_for_fresh_frames(self, camera: str | None = None) -> None:
        """Run the physics until every frame rendered from now on was exposed after this call: a scene changed
        just before (a cube placed, an arm stopped) is then what the camera shows, not the one before it."""
        age = self.max_frame_age_s(camera)
        if age > 0:
            self.run_for(age)

    def camera_matrix(self, camera: str, width: int = 640, height: int = 480) -> np.ndarray:
        """3x4 projection from robot-frame mm (homogeneous) to pixels (OpenCV convention, centres at ints)."""
        if camera not in self.camera_names:
            raise ValueError(f"unknown camera {camera!r}; the twin has {self.camera_names}")
        return camera_matrix_from_data(self.model, self.data, camera, width, height)

    def project_mm(
        self, camera: str, xyz_mm: np.ndarray, width: int = 640, height: int = 480
    ) -> tuple[float, float]:
        pixel = project_points(self.camera_matrix(camera, width, height), np.asarray(xyz_mm, float)[None])
        lens = self.camera_lens(camera, width, height)
        if lens is not None:
            pixel = lens.distort_pixels(pixel)
        u, v = pixel[0]
        return float(u), float(v)

    def close(self) -> None:
        for renderer in self._renderers.values():
            renderer.close()
        self._renderers.clear()

    def __enter__(self) -> UArmTwin:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
