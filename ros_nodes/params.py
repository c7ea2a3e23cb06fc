"""Node parameters, one way for every node: ``declare`` (an integer is accepted where a float is declared, and a
wrong type is a one-line error naming the parameter) and ``refuse_unknown`` (a parameter given to a node that
does not declare it, e.g. a misspelt ``--set twin.bogus=1``, stops the node at start, naming it and the known
ones). ``run_node`` calls ``refuse_unknown`` after building every node.

Every parameter is in SI units (m, s, m/s); the plain classes behind the nodes may keep mm (the firmware speaks
mm), converting at the node (``mm``). A parameter from before the units were SI (``RENAMED``) is refused with
its new name and unit, both when the node declares the new one and in ``refuse_unknown``."""

from __future__ import annotations

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from sslrl_core.settings import setting
from uarm.motion_limits import MotionLimit

# Declared by rclpy itself, or by its QoS-override machinery.
_BUILTIN = {"use_sim_time", "start_type_description_service"}

# Old (mm) parameter name: (new SI name, its unit). One table for every node.
RENAMED: dict[str, tuple[str, str]] = {
    "speed_mm_per_s": ("speed_m_per_s", "m/s"),  # arm_node (twin, uarm_driver)
    "tag_offset_mm": ("tag_offset_m", "metres"),  # calibration
    "heights_mm": ("heights_m", "metres"),
    "quality.max_heldout_mean_mm": ("quality.max_heldout_mean_m", "metres"),
    "quality.max_heldout_max_mm": ("quality.max_heldout_max_m", "metres"),
    "quality.max_on_table_mean_mm": ("quality.max_on_table_mean_m", "metres"),
    "quality.max_on_table_max_mm": ("quality.max_on_table_max_m", "metres"),
    "detect_pose_mm": ("detect_pose_m", "metres"),  # reset
    "cube_size_mm": ("cube_size_m", "metres"),
    "cube_xy_mm": ("cube_xy_m", "metres"),  # twin
}
_OLD_NAMES: dict[str, list[str]] = {}
for _old, (_new, _) in RENAMED.items():
    _OLD_NAMES.setdefault(_new, []).append(_old)


def renamed_message(node: Node, old: str) -> str:
    new, unit = RENAMED[old]
    return f"{node.get_name()}: parameter {old} was renamed {new} ({unit})"


def mm(metres):
    """A length (or a list of lengths) in metres as mm, for the plain classes; float noise (0.11 m ->
    110.00000000000001 mm) rounded away at 1e-6 mm."""
    if isinstance(metres, list | tuple):
        return [mm(v) for v in metres]
    return round(float(metres) * 1000.0, 6)


def _widen(default, value):
    """An integer (or a list of integers) given where a float (list of floats) is declared, as floats."""
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(default, list | tuple) and default and all(isinstance(d, float) for d in default) \
            and isinstance(value, list | tuple) and all(isinstance(v, int | float) and not isinstance(v, bool)
                                                        for v in value):
        return [float(v) for v in value]
    return value


def declare(node: Node, name: str, default, description: str):
    """Declare ``name`` with its default and description; return its value (the override when one was given)."""
    overrides = node._parameter_overrides  # rclpy's own table of params-file / -p values (no public accessor)
    for old in _OLD_NAMES.get(name, ()):
        if old in overrides:  # refused before the node acts on the new name's default
            raise ValueError(renamed_message(node, old))
    given = overrides.get(name)
    if given is not None:
        widened = _widen(default, given.value)
        if widened is not given.value:
            overrides[name] = Parameter(name, value=widened)
    try:
        return node.declare_parameter(name, default, ParameterDescriptor(description=description)).value
    except InvalidParameterTypeException:
        value = overrides[name].value if name in overrides else None
        raise ValueError(f"{node.get_name()}: parameter {name} must be a {type(default).__name__} "
                         f"like {default!r} ({description}), got {value!r}") from None
    except InvalidParameterValueException as exc:
        raise ValueError(f"{node.get_name()}: parameter {name}: {exc}") from None


def declare_all(node: Node, table: dict[str, tuple[object, str]]) -> dict[str, object]:
    """``declare`` every ``name: (default, description)`` of ``table``; return the values by name."""
    return {name: declare(node, name, default, description) for name, (default, description) in table.items()}


def unknown_parameters(node: Node) -> list[str]:
    given = set(node._parameter_overrides)
    declared = set(node._parameters)
    return sorted(n for n in given - declared - _BUILTIN if not n.startswith("qos_overrides."))


def refuse_unknown(node: Node) -> None:
    """Raise ValueError naming every parameter given to ``node`` that it does not declare (an old mm name of a
    parameter it declares: its new name and unit)."""
    unknown = unknown_parameters(node)
    renamed = [old for old in unknown if old in RENAMED and RENAMED[old][0] in node._parameters]
    if renamed:
        raise ValueError("; ".join(renamed_message(node, old) for old in renamed))
    if unknown:
        known = sorted(set(node._parameters) - _BUILTIN)
        raise ValueError(f"{node.get_name()}: unknown parameter(s) {', '.join(unknown)}; "
                         f"known parameters: {', '.join(known)}")


def declare_settings(node: Node, cls: type) -> tuple[dict[str, object], set[str]]:
    """Declare every ROS setting of dataclass ``cls`` (``sslrl_core.settings``) with its robot default and its
    description (help, unit, bounds); return (values by field name, with 0 / "" as None where the setting's
    default is None; the names given explicitly). Values are checked against the declaration: a bad one is a
    one-line ValueError naming the node and the parameter."""
    from sslrl_core.settings import SettingError, check_value, declared, from_ros

    values: dict[str, object] = {}
    given: set[str] = set()
    for d in declared(cls):
        if not d.setting.ros:
            continue
        if d.name in node._parameter_overrides:
            given.add(d.name)
        value = from_ros(d, declare(node, d.name, d.ros_default, d.describe()))
        try:
            check_value(d, value, f"{node.get_name()}: parameter", name_flag=False)
        except SettingError as exc:
            raise ValueError(str(exc)) from None
        values[d.name] = value
    return values, given


def check_update(node: Node, cls: type, params) -> str:
    """For an ``on_set_parameters`` callback: "" when every new value in ``params`` that ``cls`` declares is
    allowed by its declaration, else the reason, one line naming the node and the parameter."""
    from sslrl_core.settings import SettingError, check_value, declared, from_ros

    by_name = {d.name: d for d in declared(cls) if d.setting.ros}
    for p in params:
        d = by_name.get(p.name)
        if d is None:
            continue
        try:
            check_value(d, from_ros(d, p.value), f"{node.get_name()}: parameter", name_flag=False)
        except SettingError as exc:
            return str(exc)
    return ""


def motion_setting(limit: MotionLimit, help: str | None = None, **kwargs):
    """A ``setting`` field for one of ``uarm.motion_limits``: its default, unit and bound, declared there once."""
    return setting(limit.default, help=help or limit.help, unit=limit.unit, low=0, low_open=True, high=limit.high,
                   **kwargs)
