"""Vision and geometry for the uArm reacher: AprilTag calibration, 2D<->3D map, colour target, reward.

Plain Python on OpenCV, pyapriltags and numpy; nothing here imports ROS, torch or the rest of the project.
"""

from calibration.camera_model import (
    LensDistortion,
    ProjectiveCameraModel,
    ResidualStats,
    fit_lens_camera,
    fit_projective_camera,
)
from calibration.errors import CalibrationError, CalibrationFileError, ImageFormatError
from calibration.interfaces import Arm, CameraSource, TwinCamera
from calibration.intrinsics import CameraIntrinsics, CharucoSpec, fit_intrinsics, load_intrinsics, save_intrinsics
from calibration.reward import ReachReward, RewardResult, reach_reward
from calibration.routine import (
    PoseGrid,
    QualityThresholds,
    TopUp,
    collect_tag_samples,
    fit_camera_calibration,
    gate_on_table,
    measure_on_table,
    measure_on_table_points,
    on_table_height_error_mm,
)
from calibration.storage import CalibrationQuality, CameraCalibration, load_calibration, save_calibration
from calibration.tags import TagDetection, TagDetector
from calibration.target import (
    HsvRange,
    TargetDetection,
    TargetDetector,
    TargetDetectorConfig,
    TargetLocation,
    TargetLocator,
)

__all__ = [
    "Arm",
    "CalibrationError",
    "CalibrationFileError",
    "CalibrationQuality",
    "CameraCalibration",
    "CameraIntrinsics",
    "CharucoSpec",
    "CameraSource",
    "HsvRange",
    "ImageFormatError",
    "LensDistortion",
    "PoseGrid",
    "ProjectiveCameraModel",
    "QualityThresholds",
    "TopUp",
    "ReachReward",
    "ResidualStats",
    "RewardResult",
    "TagDetection",
    "TagDetector",
    "TargetDetection",
    "TargetDetector",
    "TargetDetectorConfig",
    "TargetLocation",
    "TargetLocator",
    "TwinCamera",
    "collect_tag_samples",
    "fit_camera_calibration",
    "fit_intrinsics",
    "fit_lens_camera",
    "fit_projective_camera",
    "gate_on_table",
    "load_calibration",
    "load_intrinsics",
    "measure_on_table",
    "measure_on_table_points",
    "on_table_height_error_mm",
    "reach_reward",
    "save_calibration",
    "save_intrinsics",
]
