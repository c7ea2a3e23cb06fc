"""Ground-truth pinhole projection of the twin's cameras (robot-frame mm -> pixels)."""

from __future__ import annotations

import mujoco
import numpy as np


def intrinsic_matrix(model: mujoco.MjModel, camera: str, width: int, height: int) -> np.ndarray:
    """3x3 camera matrix K of a named camera at a render size (OpenCV convention, centres at integers)."""
    cam = model.camera(camera)
    sensor_w, sensor_h = model.cam_sensorsize[cam.id]
    focal_x, focal_y = model.cam_intrinsic[cam.id][:2]
    principal_x, principal_y = model.cam_intrinsic[cam.id][2:]
    fx = focal_x / sensor_w * width
    fy = focal_y / sensor_h * height
    cx = (width - 1) / 2.0 + principal_x / sensor_w * width
    cy = (height - 1) / 2.0 - principal_y / sensor_h * height
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def camera_matrix_from_data(
    model: mujoco.MjModel, data: mujoco.MjData, camera: str, width: int, height: int
) -> np.ndarray:
    """3x4 P with [u, v, 1] ~ P @ [x_mm, y_mm, z_mm, 1], OpenCV pixel convention (centres at integers).

    The cameras are defined by intrinsics (focal length and sensor size), so a render of any size spans the
    same frustum; focal lengths in pixels scale with the requested width and height separately.
    """
    cam = model.camera(camera)
    intrinsic = intrinsic_matrix(model, camera, width, height)
    # MuJoCo cameras look along -z with y up; OpenCV cameras look along +z with y down.
    rotation_world_to_cam = np.diag([1.0, -1.0, -1.0]) @ data.cam_xmat[cam.id].reshape(3, 3).T
    centre_m = data.cam_xpos[cam.id]
    extrinsic = np.hstack([rotation_world_to_cam / 1000.0, (-rotation_world_to_cam @ centre_m)[:, None]])
    return intrinsic @ extrinsic


def project_points(projection: np.ndarray, points_mm: np.ndarray) -> np.ndarray:
    """(N, 3) robot-frame mm -> (N, 2) pixels with a 3x4 projection matrix."""
    points = np.asarray(points_mm, dtype=float).reshape(-1, 3)
    homogeneous = np.hstack([points, np.ones((len(points), 1))]) @ projection.T
    return homogeneous[:, :2] / homogeneous[:, 2:3]
