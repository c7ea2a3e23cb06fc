"""The learner's step cycle against the driver's watchdog bound: read from the driver's status at start, one
warning line saying what to change when the cycle does not fit well inside it."""

from __future__ import annotations

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

from ros_nodes import contract
from ros_nodes.step_deadline import check_step_deadline
from tests.ros.helpers import Probe


def test_a_cycle_well_inside_the_watchdog_passes_and_one_that_is_not_says_what_to_change():
    assert check_step_deadline(1.0, 0.0, 0.25) is None  # as fast as ready, one host
    assert check_step_deadline(1.0, 0.5, 0.25, round_trip_s=0.1) is None  # 0.725 s of 0.8 s
    warning = check_step_deadline(1.0, 0.6, 0.25, round_trip_s=0.1)  # 0.85 s: over 0.8 x 1 s
    assert "0.850 s between moves" in warning and "round trip 100 ms" in warning
    assert "step_period_s to at most 0.560 s" in warning and "watchdog_timeout_s to at least 1.062 s" in warning
    assert check_step_deadline(1.0, 0.0, 0.25, round_trip_s=0.9) is not None  # a slow link alone


def test_the_env_reads_the_drivers_bound_from_its_status_and_warns():
    from ros_nodes.ros_env import RosReacherEnv

    driver = Probe("watchdog_driver_stand_in")
    pub = driver.node.create_publisher(contract.DRIVER_STATUS.type, contract.DRIVER_STATUS.name,
                                       contract.DRIVER_STATUS.qos_pub)
    status = DiagnosticStatus(name="uarm/driver", values=[KeyValue(key="watchdog_timeout_s", value="0.5")])
    driver.node.create_timer(0.1, lambda: pub.publish(DiagnosticArray(status=[status])))
    env = RosReacherEnv(node_name="learner_deadline_test", step_period_s=0.45)
    warnings = []
    env.node.get_logger().warning = warnings.append  # the log line is what the operator sees
    try:
        warning = env.check_step_deadline(wait_s=10.0)
        assert env.watchdog_timeout_s == 0.5
        assert warning is not None and "step_period_s 0.45 s" in warning and warnings == [warning]
    finally:
        env.close()
        driver.close()
    env = RosReacherEnv(node_name="learner_deadline_silent")  # no driver: said, not checked, no delay beyond wait_s
    try:
        assert env.check_step_deadline(wait_s=0.2) is None and env.watchdog_timeout_s is None
    finally:
        env.close()
