"""MuJoCo digital twin of the uArm Swift Pro reacher, its Gymnasium env and a serial emulator of the arm."""

from sim_twin.arm import UArmTwin
from sim_twin.config import CameraConfig, RandomizationConfig, TwinConfig
from sim_twin.model import CAMERA_NAMES, TAG_ID, TAG_OFFSET_MM
from sim_twin.suction import PUMP_HOLDING, PUMP_OFF, PUMP_ON_EMPTY
from uarm.kinematics import UnreachableError, check_reachable, forward_kinematics, inverse_kinematics

__all__ = [
    "CAMERA_NAMES",
    "PUMP_HOLDING",
    "PUMP_OFF",
    "PUMP_ON_EMPTY",
    "TAG_ID",
    "TAG_OFFSET_MM",
    "CameraConfig",
    "RandomizationConfig",
    "TwinConfig",
    "UArmTwin",
    "UnreachableError",
    "check_reachable",
    "forward_kinematics",
    "inverse_kinematics",
]
