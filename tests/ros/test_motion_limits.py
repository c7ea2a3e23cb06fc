"""The motion limits are declared once (``uarm.motion_limits``): the driver, the learner's env, the supervisor and
the view accept exactly the same step sizes and speeds."""

from __future__ import annotations

import pytest

from ros_nodes.arm_node import ArmNodeConfig
from ros_nodes.ros_env import ReacherEnvConfig
from sslrl.view.steps import StepTracker
from sslrl_core.settings import declared
from uarm.motion_limits import MAX_STEP_M, SPEED_M_PER_S
from uarm.supervisor import SupervisorLimits


def _bounds(config: type, name: str) -> tuple[float, float, float]:
    d = next(d for d in declared(config) if d.name == name)
    return d.default, d.setting.low, d.setting.high


def test_every_part_reads_the_one_declaration() -> None:
    step = (MAX_STEP_M.default, 0, MAX_STEP_M.high)
    assert _bounds(ArmNodeConfig, "max_step_m") == step
    assert _bounds(ReacherEnvConfig, "max_step_m") == step  # the learner cannot send what the driver refuses
    assert _bounds(ArmNodeConfig, "speed_m_per_s") == (SPEED_M_PER_S.default, 0, SPEED_M_PER_S.high)
    assert SupervisorLimits().max_step_m == StepTracker().max_step_m == MAX_STEP_M.default


@pytest.mark.parametrize("build", [lambda v: SupervisorLimits(max_step_m=v), lambda v: StepTracker(max_step_m=v),
                                   lambda v: ReacherEnvConfig(max_step_m=v)])
def test_a_step_above_the_bound_is_refused_everywhere_and_the_bound_itself_accepted(build) -> None:
    build(MAX_STEP_M.high)
    with pytest.raises(ValueError, match="max_step_m"):
        build(MAX_STEP_M.high * 1.5)
