"""Every node's parameters are SI: each node class is built for real (in one process, on one rclpy context) and
the names it declared are checked; an old mm name is refused naming its replacement and unit."""

from __future__ import annotations

import re
import subprocess

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter

from ros_nodes.params import RENAMED, refuse_unknown
from tests.ros.helpers import start, stop

NOT_SI = re.compile(r"(_mm|_deg|_ms|mm_per_s)$")


def _declared(context, factory, **overrides) -> set[str]:
    """Build the node with ``overrides``, return the names of the parameters it declared, take it down."""
    node = factory(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])
    try:
        refuse_unknown(node)  # every override below is a parameter the node declares
        return {name for name in node._parameters if name not in ("use_sim_time", "start_type_description_service")}
    finally:
        shutdown = getattr(node, "shutdown", None)
        if shutdown is not None:
            shutdown()
        node.destroy_node()


def test_every_node_parameter_is_si(context, tmp_path):
    from ros_nodes.calibration_node import CalibrationNode
    from ros_nodes.camera_node import CameraNode
    from ros_nodes.driver_node import DriverNode
    from ros_nodes.learner_node import read_parameters
    from ros_nodes.reset_node import ResetNode
    from ros_nodes.target_node import TargetNode
    from ros_nodes.twin_node import TwinNode
    from ros_nodes.twin_serial_node import TwinSerialNode
    from sslrl.bringup.dry_run import DryRunDriverNode
    from sslrl.view.node import ViewNode

    twin_rates = {"raw_rate_hz": 0.0, "small_rate_hz": 1.0, "small_size": 16, "real_time": False}
    declared = {
        "camera": _declared(context, CameraNode, device=str(tmp_path / "no-such-video.avi")),
        "target": _declared(context, TargetNode),
        "calibration": _declared(context, CalibrationNode, directory=str(tmp_path)),
        "reset": _declared(context, ResetNode),
        "twin": _declared(context, TwinNode, **twin_rates),
        "view": _declared(context, ViewNode, port=0, niceness=0),
    }
    link = tmp_path / "uarm"
    serial_twin = TwinSerialNode(context=context, parameter_overrides=[
        Parameter("serial_link", value=str(link)), *(Parameter(k, value=v) for k, v in twin_rates.items())])
    try:
        declared["twin_serial"] = {n for n in serial_twin._parameters} - {"use_sim_time",
                                                                         "start_type_description_service"}
        declared["uarm_driver"] = _declared(context, DriverNode, port=str(link), wait_for_port_s=5.0)
        declared["uarm_driver (dry run)"] = _declared(context, DryRunDriverNode, port=str(link), wait_for_port_s=5.0)
    finally:
        serial_twin.shutdown()
        serial_twin.destroy_node()
    learner = Node("learner", context=context)
    try:
        read_parameters(learner)  # everything the learner node declares (its env declares none)
        declared["learner"] = set(learner._parameters) - {"use_sim_time", "start_type_description_service"}
    finally:
        learner.destroy_node()

    # The walk saw the parameters that were renamed, under their new names, and every arm node's speed.
    assert {"speed_m_per_s", "max_step_m", "cube_xy_m"} <= declared["twin"]
    assert {"speed_m_per_s", "port"} <= declared["uarm_driver"] and "speed_m_per_s" in declared["uarm_driver (dry run)"]
    assert {"heights_m", "tag_offset_m", "quality.max_heldout_mean_m"} <= declared["calibration"]
    assert {"detect_pose_m", "cube_size_m"} <= declared["reset"]
    assert "max_step_m" in declared["learner"] and "cube_size_m" in declared["target"]
    not_si = {node: sorted(n for n in names if NOT_SI.search(n)) for node, names in declared.items()}
    assert not any(not_si.values()), not_si
    # Every new name of the renamed table is a parameter some node declares.
    everything = set().union(*declared.values())
    assert {new for new, _ in RENAMED.values()} <= everything


def test_an_old_mm_name_is_refused_naming_the_new_parameter_and_its_unit(context):
    from ros_nodes.reset_node import ResetNode

    with pytest.raises(ValueError, match=r"^reset: parameter cube_size_mm was renamed cube_size_m \(metres\)$"):
        _declared(context, ResetNode, cube_size_mm=25.0)


@pytest.mark.slow
def test_a_node_given_an_old_mm_name_stops_with_one_line():
    proc = start("-m", "ros_nodes.reset_node", "--ros-args", "-p", "detect_pose_mm:=[110.0, -190.0, 150.0]")
    try:
        out, _ = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        out = stop(proc)
    assert proc.returncode == 2, out
    assert "error: reset: parameter detect_pose_mm was renamed detect_pose_m (metres)\n" in out, out
    assert "Traceback" not in out
