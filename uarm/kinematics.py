"""uArm Swift Pro kinematics and the firmware's reachability rules (millimetres, degrees).

Angles are the firmware's: base B in 0..180 with 90 straight ahead (+x), lower arm L measured up from
horizontal, upper arm R measured down from horizontal (both absolute, as `P2200` reports them). The
parallelogram linkage keeps the end effector vertical, so the tool point is the wrist plus a fixed front and
height offset (suction mode 0). Formulas and limits follow `shared/reference/uarm_and_real_robot_rl.md` 1.4.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FIRMWARE_DIALECTS = ("3.x", "4.x")


class UnreachableError(ValueError):
    """A Cartesian target that the firmware would refuse; the message names the target and the rule."""


@dataclass(frozen=True)
class ArmGeometry:
    """Link lengths and tool offsets of the Swift Pro (firmware constants, suction mode 0)."""

    lower_arm_mm: float = 142.07
    upper_arm_mm: float = 158.81
    shoulder_forward_mm: float = 13.2  # MATH_L2: base axis to shoulder, horizontally
    shoulder_height_mm: float = 106.6  # MATH_L1 (V3); V4's Z_BASIC is 107.4
    tool_front_mm: float = 56.65  # wrist to suction axis, horizontally
    tool_height_mm: float = 74.55  # wrist to suction-cup tip, vertically


@dataclass(frozen=True)
class FirmwareLimits:
    """Joint limits and extra workspace rules of one firmware family."""

    dialect: str
    lower_deg: tuple[float, float]
    upper_deg: tuple[float, float]
    inter_arm_deg: tuple[float, float] = (10.0, 151.0)  # elbow interior angle = 180 - L - R
    base_deg: tuple[float, float] = (0.0, 180.0)
    # V3 only: minimum stretch (mm from the base axis) as a function of tool height, piecewise linear.
    # Sampled from the reference's table of V3 reachable x (get_radius_from_height), +-5 mm.
    min_radius_by_height: tuple[tuple[float, float], ...] = ()
    max_height_mm: float | None = None


LIMITS: dict[str, FirmwareLimits] = {
    "3.x": FirmwareLimits(
        dialect="3.x",
        lower_deg=(0.0, 135.6),
        upper_deg=(0.0, 119.9),
        min_radius_by_height=(
            (-100.0, 141.0),
            (-60.0, 137.0),
            (0.0, 119.0),
            (40.0, 103.0),
            (80.0, 127.0),
            (120.0, 137.0),
            (160.0, 167.0),
        ),
        max_height_mm=170.0,  # the reference finds nothing reachable at z >= 180 on V3
    ),
    "4.x": FirmwareLimits(dialect="4.x", lower_deg=(-4.0, 135.6), upper_deg=(-4.0, 119.9)),
}


def _limits(dialect: str) -> FirmwareLimits:
    if dialect not in LIMITS:
        raise ValueError(f"unknown firmware dialect {dialect!r}; expected one of {FIRMWARE_DIALECTS}")
    return LIMITS[dialect]


def forward_kinematics(angles_deg: np.ndarray, geometry: ArmGeometry = ArmGeometry()) -> np.ndarray:
    """Firmware angles (B, L, R) in degrees -> tool tip (x, y, z) in mm."""
    base, lower, upper = np.radians(np.asarray(angles_deg, dtype=float))
    g = geometry
    stretch = (
        g.lower_arm_mm * math.cos(lower)
        + g.upper_arm_mm * math.cos(upper)
        + g.shoulder_forward_mm
        + g.tool_front_mm
    )
    height = (
        g.lower_arm_mm * math.sin(lower)
        - g.upper_arm_mm * math.sin(upper)
        + g.shoulder_height_mm
        - g.tool_height_mm
    )
    return np.array([stretch * math.sin(base), -stretch * math.cos(base), height])


def _describe(xyz: np.ndarray) -> str:
    return f"({xyz[0]:.2f}, {xyz[1]:.2f}, {xyz[2]:.2f}) mm"


def inverse_kinematics(xyz_mm: np.ndarray, geometry: ArmGeometry = ArmGeometry()) -> np.ndarray:
    """Tool tip (x, y, z) mm -> firmware angles (B, L, R) degrees, elbow up, without joint limits.

    Raises UnreachableError when no arm configuration exists (behind the base, or too far or too near).
    """
    xyz = np.asarray(xyz_mm, dtype=float)
    if xyz.shape != (3,) or not np.all(np.isfinite(xyz)):
        raise UnreachableError(f"target {xyz_mm!r} is not a finite (x, y, z) triple")
    x, y, z = xyz
    if x < 0.0:
        raise UnreachableError(f"target {_describe(xyz)} is unreachable: x < 0 (behind the base)")
    g = geometry
    base = math.degrees(math.atan2(x, -y))
    radial = math.hypot(x, y) - g.tool_front_mm - g.shoulder_forward_mm
    vertical = z + g.tool_height_mm - g.shoulder_height_mm
    reach = math.hypot(radial, vertical)
    a, b = g.lower_arm_mm, g.upper_arm_mm
    if reach > a + b or reach < abs(a - b) or reach == 0.0:
        raise UnreachableError(
            f"target {_describe(xyz)} is unreachable: wrist distance {reach:.1f} mm from the shoulder is "
            f"outside the arm's span [{abs(a - b):.1f}, {a + b:.1f}] mm"
        )
    interior = math.degrees(math.acos(np.clip((a * a + b * b - reach * reach) / (2 * a * b), -1.0, 1.0)))
    at_shoulder = math.degrees(
        math.acos(np.clip((a * a + reach * reach - b * b) / (2 * a * reach), -1.0, 1.0))
    )
    lower = math.degrees(math.atan2(vertical, radial)) + at_shoulder
    upper = 180.0 - interior - lower
    return np.array([base, lower, upper])


def check_angles(angles_deg: np.ndarray, dialect: str, target: np.ndarray | None = None) -> None:
    """Raise UnreachableError if firmware angles (B, L, R) break a joint limit of `dialect`."""
    lim = _limits(dialect)
    base, lower, upper = (float(v) for v in angles_deg)
    where = (
        f"target {_describe(target)}"
        if target is not None
        else f"angles B{base:.2f} L{lower:.2f} R{upper:.2f}"
    )
    rules = (
        ("base angle", base, lim.base_deg),
        ("lower-arm angle", lower, lim.lower_deg),
        ("upper-arm angle", upper, lim.upper_deg),
        ("inter-arm angle", 180.0 - lower - upper, lim.inter_arm_deg),
    )
    for name, value, (low, high) in rules:
        if not low <= value <= high:
            raise UnreachableError(
                f"{where} is unreachable for firmware {dialect}: {name} {value:.2f} deg outside "
                f"[{low}, {high}]"
            )


def min_radius_mm(z_mm: float, dialect: str) -> float:
    """The firmware's minimum stretch at tool height z (0 where the dialect has no such rule)."""
    table = _limits(dialect).min_radius_by_height
    if not table:
        return 0.0
    heights, radii = zip(*table, strict=True)
    return float(np.interp(z_mm, heights, radii))


def check_reachable(
    xyz_mm: np.ndarray, dialect: str = "3.x", geometry: ArmGeometry = ArmGeometry()
) -> np.ndarray:
    """Return the firmware angles for a target, or raise UnreachableError naming the broken rule."""
    lim = _limits(dialect)
    xyz = np.asarray(xyz_mm, dtype=float)
    angles = inverse_kinematics(xyz, geometry)
    check_angles(angles, dialect, xyz)
    if lim.max_height_mm is not None and xyz[2] > lim.max_height_mm:
        raise UnreachableError(
            f"target {_describe(xyz)} is unreachable for firmware {dialect}: z above {lim.max_height_mm} mm"
        )
    stretch = math.hypot(xyz[0], xyz[1])
    inner = min_radius_mm(xyz[2], dialect)
    if stretch < inner:
        raise UnreachableError(
            f"target {_describe(xyz)} is unreachable for firmware {dialect}: stretch {stretch:.1f} mm is "
            f"inside the minimum radius {inner:.1f} mm at this height"
        )
    return angles


def is_reachable(xyz_mm: np.ndarray, dialect: str = "3.x", geometry: ArmGeometry = ArmGeometry()) -> bool:
    try:
        check_reachable(xyz_mm, dialect, geometry)
    except UnreachableError:
        return False
    return True


def segment_clears_base(start_mm: np.ndarray, end_mm: np.ndarray, clearance_mm: float) -> bool:
    """Whether the XY segment start->end keeps `clearance_mm` from the base axis (V3 `routine_valid`)."""
    p0 = np.asarray(start_mm, dtype=float)[:2]
    p1 = np.asarray(end_mm, dtype=float)[:2]
    direction = p1 - p0
    length_sq = float(direction @ direction)
    t = 0.0 if length_sq == 0.0 else float(np.clip(-(p0 @ direction) / length_sq, 0.0, 1.0))
    return float(np.linalg.norm(p0 + t * direction)) >= clearance_mm


def polar_to_cartesian(stretch_mm: float, rotation_deg: float, height_mm: float) -> np.ndarray:
    """Firmware polar (S, R, H), R=90 straight ahead, -> (x, y, z) mm."""
    rot = math.radians(rotation_deg)
    return np.array([stretch_mm * math.sin(rot), -stretch_mm * math.cos(rot), height_mm])


def cartesian_to_polar(xyz_mm: np.ndarray) -> np.ndarray:
    x, y, z = (float(v) for v in xyz_mm)
    return np.array([math.hypot(x, y), math.degrees(math.atan2(x, -y)), z])
