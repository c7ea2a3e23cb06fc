"""Every node's parameters come from its config dataclasses (``sslrl_core.settings``): each node is built for
real in one process and its declared parameters are exactly its settings, described with unit and bounds; a
bad value stops it at start with one line naming the node and the parameter; the arm's live parameters are
checked against the same declaration and take effect."""

from __future__ import annotations

import pytest
from rclpy.parameter import Parameter

from ros_nodes.arm_client import SettleConfig
from ros_nodes.arm_node import ArmNodeConfig
from ros_nodes.calibration_node import CalibrationNode, CalibrationNodeConfig
from ros_nodes.camera_node import CameraNode, CameraNodeConfig
from ros_nodes.driver_node import DriverNode, SerialDriverConfig
from ros_nodes.reset_node import ResetNode, ResetNodeConfig
from ros_nodes.target_node import CubeDetectorSettings, TargetNode, TargetNodeConfig
from ros_nodes.twin_node import TwinCameraSettings, TwinNode, TwinRealismSettings
from ros_nodes.twin_serial_node import TwinSerialConfig, TwinSerialNode
from sslrl.view.node import ViewNode, ViewNodeConfig
from sslrl_core.settings import SettingError, check_value, declared, setting

_BUILTIN = {"use_sim_time", "start_type_description_service"}
TWIN_RATES = {"raw_rate_hz": 0.0, "small_rate_hz": 1.0, "small_size": 16, "real_time": False}


def _build(context, factory, **overrides):
    return factory(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in overrides.items()])


def _close(node) -> None:
    shutdown = getattr(node, "shutdown", None)
    if shutdown is not None:
        shutdown()
    node.destroy_node()


def _descriptions(node) -> dict[str, str]:
    names = [n for n in node._parameters if n not in _BUILTIN]
    return {n: d.description for n, d in zip(names, node.describe_parameters(names), strict=True)}


def _nodes(context, tmp_path):
    """(node, its config classes, the parameters it declares by other means) for every converted node, each
    taken down once the caller is done with it."""
    def one(node, configs, other=frozenset()):
        try:
            yield node, configs, set(other)
        finally:
            _close(node)

    link = tmp_path / "uarm"
    serial_twin = _build(context, TwinSerialNode, serial_link=str(link), **TWIN_RATES)
    try:  # the driver runs against the serial twin's port
        yield serial_twin, (TwinSerialConfig, TwinRealismSettings, TwinCameraSettings), set()
        yield from one(_build(context, DriverNode, port=str(link), wait_for_port_s=5.0),
                       (ArmNodeConfig, SerialDriverConfig))
    finally:
        _close(serial_twin)
    yield from one(_build(context, TwinNode, **TWIN_RATES), (ArmNodeConfig, TwinRealismSettings, TwinCameraSettings))
    yield from one(_build(context, CameraNode, device=str(tmp_path / "no-such-video.avi")), (CameraNodeConfig,))
    yield from one(_build(context, TargetNode), (TargetNodeConfig, CubeDetectorSettings))
    yield from one(_build(context, ResetNode), (ResetNodeConfig, SettleConfig))
    calibration = _build(context, CalibrationNode, directory=str(tmp_path))
    quality = {n for n in calibration._parameters if n.startswith("quality.")}
    assert quality, "the calibration's quality gates"
    yield from one(calibration, (CalibrationNodeConfig, SettleConfig, CubeDetectorSettings), quality)
    yield from one(_build(context, ViewNode, port=0, niceness=0), (ViewNodeConfig,))


def test_every_node_declares_exactly_its_settings_with_units_and_bounds(context, tmp_path):
    seen = []
    for node, configs, other in _nodes(context, tmp_path):
        settings = [d for cls in configs for d in declared(cls) if d.setting.ros]
        descriptions = _descriptions(node)
        assert set(descriptions) - other == {d.name for d in settings}, node.get_name()
        for d in settings:
            assert descriptions[d.name] == d.describe(), (node.get_name(), d.name)
            if d.setting.unit:
                assert f"[{d.setting.unit}]" in descriptions[d.name], (node.get_name(), d.name)
            if d.name not in node._parameter_overrides:  # the default the node runs with is the declared one
                value = node.get_parameter(d.name).value
                assert (list(value) if d.type is list else value) == d.ros_default, (node.get_name(), d.name)
        seen.append(node.get_name())
    assert seen == ["twin", "uarm_driver", "twin", "camera", "target", "reset", "calibration", "view"]
    # Units and bounds show in the descriptions (what `ros2 param describe` prints).
    speed = next(d for d in declared(ArmNodeConfig) if d.name == "speed_m_per_s")
    assert speed.describe() == "tool speed of moves [m/s] (in (0, 0.2])"
    pose = next(d for d in declared(ResetNodeConfig) if d.name == "detect_pose_m")
    assert pose.describe().endswith("[m] (3 values)")


@pytest.mark.parametrize("factory, overrides, message", [
    (DriverNode, {"speed_m_per_s": 0.5}, "uarm_driver: parameter speed_m_per_s must be in (0, 0.2] (m/s), got 0.5"),
    (DriverNode, {"pose_rate_hz": 0.0}, "uarm_driver: parameter pose_rate_hz must be > 0 (Hz), got 0.0"),
    (DriverNode, {"max_step_m": 0.06}, "uarm_driver: parameter max_step_m must be in (0, 0.05] (m), got 0.06"),
    (DriverNode, {"dialect": "5.x"}, "uarm_driver: parameter dialect must be one of auto, 3.x, 4.x, got '5.x'"),
    (DriverNode, {"baudrate": 0}, "uarm_driver: parameter baudrate must be >= 1, got 0"),
    (TwinNode, {"small_size": 8}, "twin: parameter small_size must be >= 16, got 8"),
    (TwinNode, {"cube_xy_m": [0.2]}, "twin: parameter cube_xy_m must be a list of 2 finite numbers (m), got [0.2]"),
    (CameraNode, {"fps": 0.0}, "camera: parameter fps must be in (0, 120] (Hz), got 0.0"),
    (CameraNode, {"exposure_auto": 2}, "camera: parameter exposure_auto must be in [-1, 1], got 2"),
    (CameraNode, {"latency_s": 2.0}, "camera: parameter latency_s must be in [0, 2) (s), got 2.0"),
    (TargetNode, {"threshold_m": 0.5}, "target: parameter threshold_m must be in (0, 0.5) (m), got 0.5"),
    (TargetNode, {"hsv_hue": [170, 180]}, "target: parameter hsv_hue[1] must be in [0, 179], got 180"),
    (TargetNode, {"camera": "side"}, "target: parameter camera must be one of top, front, got 'side'"),
    (ResetNode, {"detect_pose_m": [0.11, -0.19]},
     "reset: parameter detect_pose_m must be a list of 3 finite numbers (m), got [0.11, -0.19]"),
    (ResetNode, {"max_attempts": 0}, "reset: parameter max_attempts must be >= 1, got 0"),
    (ResetNode, {"settle_s": 11.0}, "reset: parameter settle_s must be in [0, 10] (s), got 11.0"),
    (CalibrationNode, {"cameras": ["top", "side"]},
     "calibration: parameter cameras[1] must be one of top, front, got 'side'"),
    (CalibrationNode, {"grid": [5, 0]}, "calibration: parameter grid[1] must be >= 1, got 0"),
    (CalibrationNode, {"heights_m": [0.03, 0.0]}, "calibration: parameter heights_m[1] must be > 0 (m), got 0.0"),
    (ViewNode, {"port": 70000}, "view: parameter port must be in [0, 65535], got 70000"),
    (ViewNode, {"camera_stream": "hd"},
     "view: parameter camera_stream must be one of small, raw, compressed, got 'hd'"),
])
def test_a_bad_value_stops_the_node_with_one_line_naming_it(context, factory, overrides, message):
    if factory is TwinNode:
        overrides = {**TWIN_RATES, **overrides}
    with pytest.raises(ValueError) as caught:
        _close(_build(context, factory, **overrides))
    assert str(caught.value) == message


def test_the_arm_s_live_parameters_are_checked_as_at_start_and_take_effect(context):
    twin = _build(context, TwinNode, **TWIN_RATES)
    try:
        refused = twin.set_parameters([Parameter("speed_m_per_s", value=0.5)])[0]
        assert not refused.successful
        assert refused.reason == "twin: parameter speed_m_per_s must be in (0, 0.2] (m/s), got 0.5"
        assert twin.speed_mm_per_s == 150.0 and twin.get_parameter("speed_m_per_s").value == 0.15
        fixed = twin.set_parameters([Parameter("max_step_m", value=0.01)])[0]
        assert not fixed.successful and fixed.reason == "max_step_m is fixed while the arm runs"
        results = twin.set_parameters([Parameter("speed_m_per_s", value=0.2), Parameter("pose_rate_hz", value=5.0),
                                       Parameter("pump_timeout_s", value=4.0)])
        assert all(r.successful for r in results), results
        assert (twin.speed_mm_per_s, twin.pose_rate_hz, twin.pump_timeout_s) == (200.0, 5.0, 4.0)
    finally:
        _close(twin)


def test_list_settings_check_their_length_items_and_bounds():
    from dataclasses import dataclass

    @dataclass(frozen=True)
    class Probe:
        pose_m: list[float] = setting(default_factory=lambda: [0.1, 0.2, 0.3], length=3, unit="m", help="pose",
                                      flag=None)
        hue: list[int] = setting(default_factory=lambda: [170, 10], length=2, low=0, high=179, help="hue", flag=None)
        names: list[str] = setting(default_factory=lambda: ["top"], choices=("top", "front"), help="n", flag=None)

    pose, hue, names = declared(Probe)
    assert (pose.item, hue.item, names.item) == (float, int, str)
    assert hue.describe() == "hue (2 values, each in [0, 179])"
    assert names.describe() == "n (at least 1 value) (each one of top, front)"
    check_value(pose, [0, 1, 2.5], "probe")  # integers are numbers
    for d, value, message in [
        (pose, [0.1, 0.2], "probe pose_m must be a list of 3 finite numbers (m), got [0.1, 0.2]"),
        (pose, [0.1, 0.2, float("nan")], "probe pose_m must be a list of 3 finite numbers (m), got [0.1, 0.2, nan]"),
        (pose, 0.1, "probe pose_m must be a list of 3 finite numbers (m), got 0.1"),
        (hue, [170, 1.5], "probe hue must be a list of 2 integers, got [170, 1.5]"),
        (hue, [-1, 10], "probe hue[0] must be in [0, 179], got -1"),
        (names, [], "probe names must be a list of at least 1 non-empty strings, got []"),
        (names, ["top", "side"], "probe names[1] must be one of top, front, got 'side'"),
    ]:
        with pytest.raises(SettingError) as caught:
            check_value(d, value, "probe")
        assert str(caught.value) == message
