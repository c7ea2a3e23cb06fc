"""One declaration per run setting: name, type, unit, default, help and bounds, written once on a dataclass field.

``setting(...)`` declares a field; the ``sslrl train`` flags (``sslrl.cli``), the learner node's ROS parameters
(``ros_nodes.params.declare_settings``) and the validation (``check_settings``) are generated from it, so the CLI,
the robot and the checks cannot disagree. Units are SI (``s``, ``m``); counts say what they count.

A setting whose default is None ("the preset's", "the env's") has no None on the ROS side: there 0 or "" stands
for it, so such a setting must not allow 0 itself.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import MISSING, dataclass, field
from typing import Any

SETTING = "sslrl.setting"
"""The key of a field's metadata that holds its Setting."""


class _Same:
    def __repr__(self) -> str:
        return "SAME"


SAME: Any = _Same()
"""``ros_default`` of a setting whose ROS default is its field's default."""


class SettingError(ValueError):
    """A value a setting does not allow (also a ``sslrl_core.config.ConfigError`` through its subclass there)."""


@dataclass(frozen=True)
class Setting:
    """How one run setting is checked and offered (its name, type and default are the field's)."""

    help: str
    unit: str = ""
    """SI unit (``s``, ``m``) or what a count counts (``env steps``); shown in help texts."""
    low: float | None = None
    """Lowest allowed value (inclusive unless ``low_open``)."""
    high: float | None = None
    """Highest allowed value (inclusive)."""
    low_open: bool = False
    high_open: bool = False
    """``high`` itself is not allowed."""
    choices: tuple[str, ...] = ()
    """The allowed strings (of each item, for a list of strings)."""
    length: int | None = None
    """A list setting's number of items (None: any number of at least ``min_length``)."""
    min_length: int = 1
    """A list setting's fewest items (ROS cannot type an empty list)."""
    flag: str | None = ""
    """The ``sslrl train`` flag: "" for ``--name-with-dashes``, None for no flag (not a CLI setting)."""
    aliases: tuple[str, ...] = ()
    """Older spellings of the flag, still accepted."""
    cli_required: bool = False
    """The CLI refuses to start without the flag (``--out``)."""
    ros: bool = True
    """Whether the learner node offers it as a ROS parameter."""
    ros_default: Any = SAME
    """The learner node's default where the robot wants another one than the CLI (checkpoint more often)."""
    unset: str = ""
    """What None means, for a setting whose default is None (help text)."""


def setting(default: Any = MISSING, *, default_factory: Any = MISSING, **kwargs: Any) -> Any:
    """A dataclass field declared as a run setting (keyword arguments: those of ``Setting``)."""
    meta = {SETTING: Setting(**kwargs)}
    if default_factory is not MISSING:
        return field(default_factory=default_factory, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class Declared:
    """A declared setting with what its field says: the base type, whether None is allowed, the default."""

    name: str
    type: type
    optional: bool
    default: Any
    setting: Setting
    item: type | None = None
    """The items' type of a list setting (``list[float]``: float); bounds and choices apply to each item."""

    @property
    def flag(self) -> str | None:
        if self.setting.flag is None:
            return None
        return self.setting.flag or "--" + self.name.replace("_", "-")

    @property
    def ros_default(self) -> Any:
        """The ROS parameter's default: the robot's own, else the field's, with None as 0 or ""."""
        value = self.default if self.setting.ros_default is SAME else self.setting.ros_default
        if value is None:
            return "" if self.type is str else self.type(0)
        return value

    def describe(self, *, choices: bool = True) -> str:
        """The help text with unit, bounds, the choices (unless the caller shows them) and what None means."""
        parts = [self.setting.help]
        if self.setting.unit:
            parts.append(f"[{self.setting.unit}]")
        bounds = _bounds_text(self.setting)
        if self.type is list:
            count = _count_text(self.setting)
            parts.append(f"({count}, each {bounds})" if bounds else f"({count})")
        elif bounds:
            parts.append(f"({bounds})")
        if choices and self.setting.choices:
            each = "each " if self.type is list else ""
            parts.append(f"({each}one of {', '.join(self.setting.choices)})")
        text = " ".join(parts)
        if self.optional and self.setting.unset:
            text += f"; unset: {self.setting.unset}"
        return text


def declared(cls: type) -> list[Declared]:
    """The settings of dataclass ``cls``, in field order (fields without ``setting(...)`` are not settings)."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        meta = f.metadata.get(SETTING)
        if meta is None:
            continue
        base, optional = _base_type(hints[f.name])
        default = f.default if f.default is not MISSING else (
            f.default_factory() if f.default_factory is not MISSING else None)
        out.append(Declared(f.name, base, optional, default, meta, _item_type(hints[f.name], base)))
    return out


def _base_type(tp: Any) -> tuple[type, bool]:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return _base_type(args[0])[0], True
    origin = typing.get_origin(tp)
    return (origin or tp), False


def _item_type(tp: Any, base: type) -> type | None:
    if base is not list:
        return None
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        tp = next(a for a in typing.get_args(tp) if a is not type(None))
    args = typing.get_args(tp)
    return args[0] if args else None


def _bounds_text(s: Setting) -> str:
    if s.low is None and s.high is None:
        return ""
    if s.high is None:
        return f"> {s.low:g}" if s.low_open else f">= {s.low:g}"
    high = ")" if s.high_open else "]"
    if s.low is None:
        return f"< {s.high:g}" if s.high_open else f"<= {s.high:g}"
    low = "(" if s.low_open else "["
    return f"in {low}{s.low:g}, {s.high:g}{high}"


def _count_text(s: Setting) -> str:
    if s.length is not None:
        return f"{s.length} value{'s' if s.length != 1 else ''}"
    return f"at least {s.min_length} value{'s' if s.min_length != 1 else ''}"


def check_value(d: Declared, value: Any, where: str, *, name_flag: bool = True) -> None:
    """Raise SettingError (one line naming the setting, and its flag unless ``name_flag`` is false) unless
    ``value`` is allowed for ``d``."""
    flag = f" ({d.flag})" if d.flag and name_flag else ""
    name = f"{where} {d.name}{flag}"
    if value is None:
        if d.optional:
            return
        raise SettingError(f"{name} must be set, got None")
    if d.type is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SettingError(f"{name} must be an integer, got {value!r}")
    elif d.type is float:
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise SettingError(f"{name} must be a finite number{_unit(d)}, got {value!r}")
    elif d.type is bool:
        if not isinstance(value, bool):
            raise SettingError(f"{name} must be true or false, got {value!r}")
    elif d.type is str:
        if not isinstance(value, str) or not value.strip():
            raise SettingError(f"{name} must be a non-empty string, got {value!r}")
    elif d.type is dict:
        if not isinstance(value, dict):
            raise SettingError(f"{name} must be a mapping, got {value!r}")
    elif d.type is list:
        _check_list(d, value, name)
        return
    _check_scalar(d, d.type, value, name)


def _check_scalar(d: Declared, tp: type, value: Any, name: str) -> None:
    """Choices and bounds of a value already of type ``tp`` (one item of a list setting: ``name`` says which)."""
    s = d.setting
    if s.choices and value not in s.choices:
        raise SettingError(f"{name} must be one of {', '.join(s.choices)}, got {value!r}")
    if tp in (int, float):
        too_low = s.low is not None and (value <= s.low if s.low_open else value < s.low)
        too_high = s.high is not None and (value >= s.high if s.high_open else value > s.high)
        if too_low or too_high:
            raise SettingError(f"{name} must be {_bounds_text(s)}{_unit(d)}, got {value}")


_ITEM_WORDS = {int: "integers", float: "finite numbers", str: "non-empty strings", bool: "true/false values"}


def _item_ok(tp: type | None, item: Any) -> bool:
    if tp is int:
        return isinstance(item, int) and not isinstance(item, bool)
    if tp is float:
        return isinstance(item, int | float) and not isinstance(item, bool) and math.isfinite(item)
    if tp is str:
        return isinstance(item, str) and bool(item.strip())
    if tp is bool:
        return isinstance(item, bool)
    return True


def _check_list(d: Declared, value: Any, name: str) -> None:
    s = d.setting
    words = _ITEM_WORDS.get(d.item, "values")
    count = s.length if s.length is not None else f"at least {s.min_length}"
    ok = isinstance(value, list | tuple) and all(_item_ok(d.item, v) for v in value) and (
        len(value) == s.length if s.length is not None else len(value) >= s.min_length)
    if not ok:
        raise SettingError(f"{name} must be a list of {count} {words}{_unit(d)}, got {value!r}")
    for i, item in enumerate(value):
        _check_scalar(d, d.item, item, f"{name}[{i}]")


def _unit(d: Declared) -> str:
    numbers = d.type is float or (d.type is list and d.item is float)
    return f" ({d.setting.unit})" if d.setting.unit and numbers else ""


def check_settings(obj: Any, where: str) -> None:
    """Check every declared setting of dataclass instance ``obj`` (``where``: how errors name it)."""
    for d in declared(type(obj)):
        check_value(d, getattr(obj, d.name), where)


def from_ros(d: Declared, value: Any) -> Any:
    """A ROS parameter's value as the setting's: 0 or "" back to None for a setting whose default is None, an
    integer where a float is declared as a float."""
    if d.type is list:  # rclpy may hand an array.array back
        items = list(value)
        if d.item is float:
            items = [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in items]
        return items
    if d.optional and value in (0, "") and not isinstance(value, bool):
        return None
    if d.type is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value
