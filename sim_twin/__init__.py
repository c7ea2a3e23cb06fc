"""MuJoCo digital twin of the uArm Swift Pro reacher, its Gymnasium env and a serial emulator of the arm."""

from sim_twin.gl import configure_gl

configure_gl()  # before anything below imports mujoco: EGL, on the process's own GPU where there is one

from sim_twin.arm import UArmTwin  # noqa: E402
from sim_twin.config import CameraConfig, RandomizationConfig, TwinConfig  # noqa: E402
from sim_twin.model import CAMERA_NAMES, TAG_ID, TAG_OFFSET_MM  # noqa: E402
from sim_twin.suction import PUMP_HOLDING, PUMP_OFF, PUMP_ON_EMPTY  # noqa: E402
from uarm.kinematics import UnreachableError, check_reachable, forward_kinematics, inverse_kinematics  # noqa: E402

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
