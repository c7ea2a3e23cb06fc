"""A camera map on the wire: ``sensor_msgs/CameraInfo`` whose P is the 3x4 projection from uarm_base metres
to ideal pixels (the fitted model is in millimetres internally) and, when the map has a lens model, K and D
(``plumb_bob``) are the lens: raw pixels are undistorted with K and D before P applies."""

from __future__ import annotations

import numpy as np
from sensor_msgs.msg import CameraInfo

from calibration.camera_model import LensDistortion, ProjectiveCameraModel
from calibration.storage import CameraCalibration
from ros_nodes import contract

_MM_TO_M = np.diag([1000.0, 1000.0, 1000.0, 1.0])  # X_mm = 1000 X_m


def to_camera_info(calibration: CameraCalibration, stamp) -> CameraInfo:
    msg = CameraInfo()
    msg.header.stamp = stamp
    msg.header.frame_id = contract.BASE_FRAME
    msg.width, msg.height = (int(v) for v in calibration.image_size)
    msg.p = [float(v) for v in (calibration.model.projection @ _MM_TO_M).reshape(-1)]
    lens = calibration.model.lens
    if lens is not None:
        msg.distortion_model = "plumb_bob"
        msg.k = [float(v) for v in lens.camera_matrix.reshape(-1)]
        msg.d = [float(v) for v in lens.dist_coeffs]
    return msg


def model_from_camera_info(msg: CameraInfo) -> ProjectiveCameraModel:
    p_m = np.asarray(msg.p, dtype=float).reshape(3, 4)
    if not np.any(p_m):
        raise ValueError("camera map message has an all-zero projection")
    lens = None
    if len(msg.d) > 0:
        lens = LensDistortion(np.asarray(msg.k, dtype=float).reshape(3, 3), np.asarray(msg.d, dtype=float))
    return ProjectiveCameraModel(p_m @ np.linalg.inv(_MM_TO_M), lens)
