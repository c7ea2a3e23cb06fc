"""The one safety geometry of the arm: table height, move box, workspace, keep-out volumes and the start pose.

Defined once, in ``config/ros/safety.yaml`` (optionally overridden key by key by a site file), and read by
every part that needs a limit: the arm supervisor, the twin, the target node, the reset routine and the
operator commands. Metres in frame ``uarm_base``; every z except ``table_z_m`` is a height above the table top,
so measuring a new table height (``write_table_height``) moves every box with it.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parent.parent
DEFAULT_PATH = ROOT / "config" / "ros" / "safety.yaml"
SITE_PATH = ROOT / "config" / "ros" / "safety.site.yaml"
SITE_ENV = "SSLRL_SAFETY_FILE"  # names the site file instead of SITE_PATH
_KEYS = ("table_z_m", "min_tool_height_m", "move_box", "workspace", "home", "keep_out", "path_step_deg")


class SafetyConfigError(ValueError):
    """The safety file is missing, unreadable or inconsistent; the message names the file and the key."""


@dataclass(frozen=True)
class Box:
    """Axis-aligned box, metres, absolute in uarm_base."""

    low: tuple[float, float, float]
    high: tuple[float, float, float]

    def contains(self, point, tol: float = 1e-9) -> bool:
        p = np.asarray(point, float)
        return bool(np.all(p >= np.asarray(self.low) - tol) and np.all(p <= np.asarray(self.high) + tol))

    def clip(self, point) -> np.ndarray:
        return np.clip(np.asarray(point, float), self.low, self.high)

    def inside(self, other: Box) -> bool:
        return self.contains(other.low) and self.contains(other.high)

    def describe(self) -> str:
        return f"[{', '.join(f'{v:.3f}' for v in self.low)}]..[{', '.join(f'{v:.3f}' for v in self.high)}] m"


@dataclass(frozen=True)
class KeepOut:
    """A named volume the tool never enters; z is a height above the table."""

    name: str
    low: tuple[float, float, float]
    high: tuple[float, float, float]


@dataclass(frozen=True)
class SafetyGeometry:
    """Boxes are (x, y, height above the table) corners in metres; methods give them absolute in uarm_base."""

    table_z_m: float
    min_tool_height_m: float
    move_low: tuple[float, float, float]
    move_high: tuple[float, float, float]
    workspace_low: tuple[float, float, float]
    workspace_high: tuple[float, float, float]
    home_above_table: tuple[float, float, float]
    keep_out: tuple[KeepOut, ...] = ()
    path_step_deg: float = 1.0
    source: str = ""  # the file(s) it was read from, for messages

    def _absolute(self, low, high) -> Box:
        lift = np.array([0.0, 0.0, self.table_z_m])
        return Box(tuple((np.asarray(low) + lift).tolist()), tuple((np.asarray(high) + lift).tolist()))

    def move_box(self) -> Box:
        return self._absolute(self.move_low, self.move_high)

    def workspace_box(self) -> Box:
        return self._absolute(self.workspace_low, self.workspace_high)

    def keep_out_boxes(self) -> tuple[tuple[str, Box], ...]:
        return tuple((k.name, self._absolute(k.low, k.high)) for k in self.keep_out)

    def home_m(self) -> np.ndarray:
        return np.asarray(self.home_above_table, float) + np.array([0.0, 0.0, self.table_z_m])

    def floor_z_m(self) -> float:
        """The lowest z the tool tip may reach anywhere."""
        return self.table_z_m + self.min_tool_height_m

    def violation(self, point_m) -> str | None:
        """Why a tool position breaks the geometry (table floor, keep-out), or None."""
        p = np.asarray(point_m, float)
        if p[2] < self.floor_z_m() - 1e-9:
            return (f"z {p[2]:.3f} m is below the table floor {self.floor_z_m():.3f} m (table_z_m "
                    f"{self.table_z_m:.3f} + min_tool_height_m {self.min_tool_height_m:.3f})")
        for name, box in self.keep_out_boxes():
            if box.contains(p):
                return f"it enters keep-out volume {name!r} {box.describe()}"
        return None


def _triple(value, where: str) -> tuple[float, float, float]:
    try:
        out = tuple(float(v) for v in value)
    except (TypeError, ValueError):
        raise SafetyConfigError(f"{where} must be three numbers (m), got {value!r}") from None
    if len(out) != 3 or not all(math.isfinite(v) for v in out):
        raise SafetyConfigError(f"{where} must be three finite numbers (m), got {value!r}")
    return out  # type: ignore[return-value]


def _box(entry, where: str) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    if not isinstance(entry, dict) or set(entry) != {"low", "high"}:
        raise SafetyConfigError(f"{where} must be a mapping with exactly 'low' and 'high', got {entry!r}")
    low, high = _triple(entry["low"], f"{where}.low"), _triple(entry["high"], f"{where}.high")
    if any(lo >= hi for lo, hi in zip(low, high, strict=True)):
        raise SafetyConfigError(f"{where}: low {list(low)} must be below high {list(high)} on every axis")
    return low, high


def _read(path: Path) -> dict:
    try:
        doc = yaml.safe_load(path.read_text()) or {}
    except OSError as exc:
        raise SafetyConfigError(f"{path}: cannot read the safety file ({exc.strerror or exc})") from exc
    except yaml.YAMLError as exc:
        raise SafetyConfigError(f"{path}: not valid YAML ({exc})") from exc
    if not isinstance(doc, dict):
        raise SafetyConfigError(f"{path}: the safety file must be a mapping of {', '.join(_KEYS)}")
    unknown = sorted(set(doc) - set(_KEYS))
    if unknown:
        raise SafetyConfigError(f"{path}: unknown key(s) {unknown}; known keys: {', '.join(_KEYS)}")
    return doc


def geometry_from_mapping(doc: dict, source: str) -> SafetyGeometry:
    """Build and check a SafetyGeometry from the merged YAML mapping; errors name ``source`` and the key."""
    missing = [k for k in _KEYS if k not in doc]
    if missing:
        raise SafetyConfigError(f"{source}: missing key(s) {missing}")
    try:
        table = float(doc["table_z_m"])
        floor = float(doc["min_tool_height_m"])
        step = float(doc["path_step_deg"])
    except (TypeError, ValueError) as exc:
        raise SafetyConfigError(f"{source}: table_z_m, min_tool_height_m and path_step_deg must be numbers "
                                f"({exc})") from None
    if not (math.isfinite(table) and abs(table) <= 0.5):
        raise SafetyConfigError(f"{source}: table_z_m must be within 0.5 m of the arm's base plane, got {table}")
    if not 0.0 <= floor <= 0.1:
        raise SafetyConfigError(f"{source}: min_tool_height_m must be in [0, 0.1] m, got {floor}")
    if not 0.1 <= step <= 10.0:
        raise SafetyConfigError(f"{source}: path_step_deg must be in [0.1, 10] degrees, got {step}")
    move_low, move_high = _box(doc["move_box"], f"{source}: move_box")
    ws_low, ws_high = _box(doc["workspace"], f"{source}: workspace")
    keep_out_doc = doc["keep_out"] or {}
    if not isinstance(keep_out_doc, dict):
        raise SafetyConfigError(f"{source}: keep_out must map names to {{low, high}} boxes")
    keep_out = tuple(KeepOut(str(name), *_box(entry, f"{source}: keep_out.{name}"))
                     for name, entry in keep_out_doc.items())
    geometry = SafetyGeometry(table, floor, move_low, move_high, ws_low, ws_high,
                              _triple(doc["home"], f"{source}: home"), keep_out, step, source)
    if not geometry.workspace_box().inside(geometry.move_box()):
        raise SafetyConfigError(f"{source}: the move box {geometry.move_box().describe()} must lie inside the "
                                f"workspace {geometry.workspace_box().describe()}")
    if move_low[2] < floor:
        raise SafetyConfigError(f"{source}: the move box's low z {move_low[2]} m is below min_tool_height_m {floor}")
    home = geometry.home_m()
    if not geometry.workspace_box().contains(home) or geometry.violation(home):
        raise SafetyConfigError(f"{source}: home {home.round(3).tolist()} m must lie in the workspace, above the "
                                "floor and outside every keep-out volume")
    for name, box in geometry.keep_out_boxes():
        if box.contains(home):
            raise SafetyConfigError(f"{source}: home lies inside keep-out volume {name!r}")
    return geometry


def site_path() -> Path:
    """The site override file: $SSLRL_SAFETY_FILE, else config/ros/safety.site.yaml."""
    named = os.environ.get(SITE_ENV)
    return Path(named) if named else SITE_PATH


def load_safety_geometry(path: str | os.PathLike | None = None) -> SafetyGeometry:
    """The safety geometry: ``config/ros/safety.yaml`` with the keys of ``path`` laid over it.

    ``path`` None: the site file (``site_path()``) if it exists. A file may hold only the keys it changes
    (typically ``table_z_m``). Raises SafetyConfigError naming the file and key of any problem."""
    doc = _read(DEFAULT_PATH)
    sources = [str(DEFAULT_PATH)]
    override = Path(path) if path is not None else site_path()
    if path is not None and not override.is_file():
        raise SafetyConfigError(f"{override}: safety file not found")
    if override.is_file() and override.resolve() != DEFAULT_PATH.resolve():
        site = _read(override)
        if "keep_out" in site and site["keep_out"] is not None and not isinstance(site["keep_out"], dict):
            raise SafetyConfigError(f"{override}: keep_out must map names to {{low, high}} boxes")
        doc = {**doc, **site}
        sources.append(str(override))
    return geometry_from_mapping(doc, " + ".join(sources))


def write_table_height(path: str | os.PathLike, table_z_m: float) -> SafetyGeometry:
    """Set ``table_z_m`` in the file at ``path`` (a site file; created if missing, other keys kept), atomically,
    and return the geometry it now gives. Nothing is written when the result would be invalid."""
    path = Path(path)
    value = float(table_z_m)
    doc = _read(path) if path.is_file() else {}
    doc["table_z_m"] = round(value, 6)
    base = _read(DEFAULT_PATH) if path.resolve() != DEFAULT_PATH.resolve() else {}
    geometry = geometry_from_mapping({**base, **doc}, str(path))  # validate before touching the file
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write("# Site safety values (uarm/safety.py); keys missing here come from config/ros/safety.yaml\n")
            yaml.safe_dump(doc, handle, sort_keys=False)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return geometry
