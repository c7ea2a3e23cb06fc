"""Builds the MJCF of the uArm Swift Pro, its suction cup, the table, the cube and the two cameras.

World frame = robot frame in metres (the API converts to millimetres). Every element is named. The arm is a
chain base_yaw -> shoulder -> elbow -> wrist_pitch; the wrist servo plays the parallelogram linkage, holding
the end effector vertical (wrist = -(shoulder + elbow)), so the tool tip follows the firmware's kinematics.
The AprilTag texture is generated here from `calibration.tag_image` and passed as an in-memory asset.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from calibration.tag_image import tag36h11_image
from sim_twin.config import NATIVE_HEIGHT, NATIVE_WIDTH, CameraConfig, TwinConfig, look_at_xyaxes

TAG_ID = 0
TAG_OFFSET_MM = np.array([0.0, 0.0, 90.0])  # tag centre above the suction-cup tip, on the suction axis
CAMERA_NAMES = ("top", "front")
MAX_RENDER_SIZE = (1920, 1440)  # offscreen buffer; `render` accepts any size up to this
PIXEL_PITCH_M = 3e-6  # virtual sensor pixel; only the ratio focal / sensor matters

_TAG_ASSET = f"tag36h11_{TAG_ID}.png"
_CUP_RADIUS_MM = 9.0
_CUP_HEIGHT_MM = 10.0


def _fmt(values: np.ndarray | tuple[float, ...] | list[float]) -> str:
    return " ".join(f"{float(v):.6g}" for v in values)


def _m(mm: np.ndarray | tuple[float, ...] | float) -> np.ndarray:
    return np.asarray(mm, dtype=float) / 1000.0


def _jitter_rgba(rgba: tuple[float, ...], rng: np.random.Generator | None, amount: float) -> np.ndarray:
    colour = np.asarray(rgba, dtype=float).copy()
    if rng is not None and amount > 0:
        colour[:3] = np.clip(colour[:3] + rng.uniform(-amount, amount, 3), 0.0, 1.0)
    return colour


def _camera_xml(name: str, camera: CameraConfig, config: TwinConfig, rng: np.random.Generator | None) -> str:
    eye = np.asarray(camera.eye_mm, float)
    target = np.asarray(camera.target_mm, float)
    fovy = camera.fovy_deg
    rand = config.randomization
    if rng is not None and rand is not None:
        eye = eye + rng.uniform(-rand.camera_position_mm, rand.camera_position_mm, 3)
        target = target + rng.uniform(-rand.camera_target_mm, rand.camera_target_mm, 3)
        fovy = fovy + rng.uniform(-rand.fovy_deg, rand.fovy_deg)
    # Intrinsics instead of fovy: the frustum is then fixed, so a 100x100 render equals the native 640x480
    # image resized to 100x100, which is what the real pipeline feeds the learner.
    focal_px = (NATIVE_HEIGHT / 2) / math.tan(math.radians(fovy) / 2)
    focal_m = focal_px * PIXEL_PITCH_M
    sensor = (NATIVE_WIDTH * PIXEL_PITCH_M, NATIVE_HEIGHT * PIXEL_PITCH_M)
    xyaxes = look_at_xyaxes(eye, target, np.asarray(camera.up, float))
    return (
        f'<camera name="{name}" pos="{_fmt(_m(eye))}" xyaxes="{_fmt(xyaxes)}" '
        f'resolution="{NATIVE_WIDTH} {NATIVE_HEIGHT}" sensorsize="{_fmt(sensor)}" '
        f'focal="{focal_m:.8g} {focal_m:.8g}"/>'
    )


def tag_texture_png() -> bytes:
    """The tag36h11 image of TAG_ID as PNG bytes (RGB), with its white quiet zone."""
    gray = tag36h11_image(TAG_ID, pixels_per_bit=16, white_border_bits=1)
    ok, encoded = cv2.imencode(".png", cv2.cvtColor(gray, cv2.COLOR_GRAY2BGR))
    if not ok:
        raise RuntimeError("cv2.imencode failed to encode the AprilTag texture")
    return encoded.tobytes()


def build_mjcf(config: TwinConfig, rng: np.random.Generator | None = None) -> tuple[str, dict[str, bytes]]:
    """Return (MJCF text, in-memory assets). `rng` draws the optional randomisation of config."""
    g = config.geometry
    rand = config.randomization if rng is not None else None
    jitter = rand.colour_jitter if rand is not None else 0.0
    light_scale = rng.uniform(*rand.light_scale) if rand is not None else 1.0
    table_z = config.table_height_mm / 1000.0
    half_cube = config.cube_size_mm / 2000.0
    shoulder = _m((g.shoulder_forward_mm, 0.0, g.shoulder_height_mm))
    lower = g.lower_arm_mm / 1000.0
    upper = g.upper_arm_mm / 1000.0
    # End-effector frame: origin at the wrist axis, axes parallel to the turntable's.
    tip = _m((g.tool_front_mm, 0.0, -g.tool_height_mm))
    tag_centre = tip + _m(TAG_OFFSET_MM)
    cup_half = _CUP_HEIGHT_MM / 2000.0
    housing_bottom = tip[2] + 0.028
    housing_top = tag_centre[2] - 0.0005
    housing_half_z = (housing_top - housing_bottom) / 2
    tag_half = config.tag_side_mm / 2000.0
    tag_vertices = [
        -tag_half,
        -tag_half,
        0,
        tag_half,
        -tag_half,
        0,
        tag_half,
        tag_half,
        0,
        -tag_half,
        tag_half,
        0,
    ]
    arm_rgba = _jitter_rgba((0.12, 0.12, 0.14, 1.0), rng, jitter)
    accent_rgba = _jitter_rgba((0.82, 0.82, 0.84, 1.0), rng, jitter)
    table_rgba = _jitter_rgba(config.table_rgba, rng, jitter)
    cube_rgba = _jitter_rgba(config.cube_rgba, rng, jitter)
    key = 0.75 * light_scale
    fill = 0.3 * light_scale
    quality = 'shadowsize="512" offsamples="0"' if config.fast_render else ""
    top_camera = _camera_xml("top", config.top_camera, config, rng)
    front_camera = _camera_xml("front", config.front_camera, config, rng)
    xml = f"""
<mujoco model="uarm_swift_pro_reacher">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{config.timestep_s}" integrator="implicitfast" cone="elliptic" impratio="5"/>
  <visual>
    <global offwidth="{MAX_RENDER_SIZE[0]}" offheight="{MAX_RENDER_SIZE[1]}"/>
    <quality {quality}/>
    <headlight ambient="{_fmt([0.25 * light_scale] * 3)}" diffuse="{_fmt([0.2 * light_scale] * 3)}"
               specular="0 0 0"/>
  </visual>
  <asset>
    <texture name="tag_texture" type="2d" file="{_TAG_ASSET}"/>
    <texture name="sky_texture" type="skybox" builtin="gradient" rgb1="0.62 0.64 0.66" rgb2="0.3 0.3 0.32"
             width="64" height="64"/>
    <material name="tag_material" texture="tag_texture" specular="0" shininess="0" reflectance="0"/>
    <material name="arm_material" rgba="{_fmt(arm_rgba)}" specular="0.2"/>
    <material name="accent_material" rgba="{_fmt(accent_rgba)}" specular="0.2"/>
    <material name="table_material" rgba="{_fmt(table_rgba)}" specular="0.05"/>
    <material name="cube_material" rgba="{_fmt(cube_rgba)}" specular="0.1"/>
    <mesh name="tag_mesh" vertex="{_fmt(tag_vertices)}" texcoord="0 1 1 1 1 0 0 0" face="0 1 2 0 2 3"
          inertia="shell"/>
  </asset>
  <default>
    <default class="arm_joint">
      <joint type="hinge" axis="0 -1 0" damping="0.05" armature="0.01"/>
      <position kp="200" dampratio="1"/>
    </default>
    <default class="arm_visual">
      <geom contype="0" conaffinity="0" material="arm_material" density="400"/>
    </default>
  </default>
  <worldbody>
    <light name="key_light" pos="0.5 -0.3 1.2" dir="-0.25 0.2 -1" directional="true" castshadow="true"
           diffuse="{_fmt([key] * 3)}" specular="0.1 0.1 0.1"/>
    <light name="fill_light" pos="0.3 0.5 0.8" dir="-0.1 -0.5 -1" directional="true" castshadow="false"
           diffuse="{_fmt([fill] * 3)}" specular="0 0 0"/>
    <geom name="floor" type="plane" pos="0 0 {table_z - 0.75:.6g}" size="3 3 0.1" rgba="0.32 0.31 0.3 1"
          contype="0" conaffinity="0"/>
    <geom name="table_top" type="box" pos="0.2 0 {table_z - 0.02:.6g}" size="0.45 0.45 0.02"
          material="table_material" friction="0.8 0.01 0.001"/>
    {top_camera}
    {front_camera}
    <body name="base" pos="0 0 {table_z:.6g}">
      <geom name="base_housing" type="cylinder" pos="0 0 0.045" size="0.065 0.045" material="arm_material"/>
      <body name="turntable" gravcomp="1">
        <joint name="base_yaw" class="arm_joint" axis="0 0 1" range="{-math.pi / 2:.6f} {math.pi / 2:.6f}"/>
        <geom name="turntable_column" class="arm_visual" type="box" pos="0.005 0 0.1" size="0.03 0.04 0.012"/>
        <body name="lower_arm" pos="{_fmt(shoulder)}" gravcomp="1">
          <joint name="shoulder" class="arm_joint" range="{math.radians(-4):.6f} {math.radians(136):.6f}"/>
          <geom name="lower_arm_link" class="arm_visual" type="capsule" size="0.011"
                fromto="0 0 0 {lower:.6g} 0 0"/>
          <body name="upper_arm" pos="{lower:.6g} 0 0" gravcomp="1">
            <joint name="elbow" class="arm_joint" range="{math.radians(-171):.6f} {math.radians(-28):.6f}"/>
            <geom name="upper_arm_link" class="arm_visual" type="capsule" size="0.009"
                  fromto="0 0 0 {upper:.6g} 0 0"/>
            <body name="end_effector" pos="{upper:.6g} 0 0" gravcomp="1">
              <joint name="wrist_pitch" class="arm_joint"
                     range="{math.radians(-6):.6f} {math.radians(125):.6f}"/>
              <geom name="wrist_bracket" class="arm_visual" type="box" size="{tip[0] / 2:.6g} 0.012 0.008"
                    pos="{tip[0] / 2:.6g} 0 0"/>
              <geom name="effector_housing" class="arm_visual" type="box" material="accent_material"
                    size="0.021 0.021 {housing_half_z:.6g}"
                    pos="{tip[0]:.6g} 0 {housing_bottom + housing_half_z:.6g}"/>
              <geom name="suction_shaft" class="arm_visual" type="cylinder" size="0.004 0.009"
                    pos="{tip[0]:.6g} 0 {tip[2] + 2 * cup_half + 0.009:.6g}"/>
              <geom name="suction_cup" type="cylinder" size="{_CUP_RADIUS_MM / 1000:.6g} {cup_half:.6g}"
                    pos="{tip[0]:.6g} 0 {tip[2] + cup_half:.6g}" rgba="0.9 0.9 0.85 1" density="400"
                    friction="1.0 0.01 0.001"/>
              <geom name="tag_plate" type="mesh" mesh="tag_mesh" material="tag_material" contype="0"
                    conaffinity="0" pos="{_fmt(tag_centre)}" mass="0.001"/>
              <site name="tool_tip" pos="{_fmt(tip)}" size="0.002"/>
              <site name="tag_centre" pos="{_fmt(tag_centre)}" size="0.002"/>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="cube" pos="0.22 0 {table_z + half_cube:.6g}">
      <freejoint name="cube_free"/>
      <geom name="cube_geom" type="box" size="{_fmt([half_cube] * 3)}" material="cube_material"
            density="{config.cube_density_kg_m3:.6g}" friction="0.8 0.01 0.001" condim="4"/>
    </body>
  </worldbody>
  <equality>
    <weld name="suction_weld" body1="end_effector" body2="cube" active="false" solref="0.004 1"/>
  </equality>
  <actuator>
    <position name="base_yaw_servo" class="arm_joint" joint="base_yaw"/>
    <position name="shoulder_servo" class="arm_joint" joint="shoulder"/>
    <position name="elbow_servo" class="arm_joint" joint="elbow"/>
    <position name="wrist_servo" class="arm_joint" joint="wrist_pitch"/>
  </actuator>
</mujoco>
"""
    return xml, {_TAG_ASSET: tag_texture_png()}
