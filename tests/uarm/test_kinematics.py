import numpy as np
import pytest

from uarm.kinematics import (
    UnreachableError,
    check_reachable,
    forward_kinematics,
    inverse_kinematics,
    is_reachable,
    segment_clears_base,
)


def _workspace_grid() -> np.ndarray:
    xs, ys, zs = np.meshgrid(np.linspace(0, 380, 39), np.linspace(-360, 360, 37), np.linspace(-120, 200, 33))
    return np.stack([xs.ravel(), ys.ravel(), zs.ravel()], axis=1)


@pytest.mark.parametrize("dialect", ["3.x", "4.x"])
def test_fk_of_ik_is_within_half_a_millimetre_across_the_reachable_workspace(dialect: str) -> None:
    reachable = [p for p in _workspace_grid() if is_reachable(p, dialect)]
    assert len(reachable) > 2000
    errors = [np.linalg.norm(forward_kinematics(check_reachable(p, dialect)) - p) for p in reachable]
    assert max(errors) < 0.5


# (z, x_min, x_max) of the reference's table of reachable x at y = 0 (+-5 mm there).
_REFERENCE_TABLE = {
    "3.x": [
        (-100, 141, 299),
        (-60, 137, 341),
        (0, 119, 359),
        (80, 127, 357),
        (120, 137, 339),
        (160, 167, 289),
    ],
    "4.x": [
        (-100, 133, 311),
        (-60, 127, 345),
        (80, 119, 357),
        (120, 127, 347),
        (160, 147, 309),
        (180, 189, 269),
    ],
}


@pytest.mark.parametrize("dialect", ["3.x", "4.x"])
def test_reach_along_x_matches_the_firmware_table(dialect: str) -> None:
    for z, x_min, x_max in _REFERENCE_TABLE[dialect]:
        xs = [x for x in np.arange(0.0, 420.0, 1.0) if is_reachable((x, 0.0, z), dialect)]
        assert abs(min(xs) - x_min) <= 5 and abs(max(xs) - x_max) <= 5, (z, min(xs), max(xs))


@pytest.mark.parametrize(
    ("target", "dialect", "rule"),
    [
        ((-50.0, 0.0, 100.0), "4.x", "x < 0"),
        (
            (0.0, 0.0, 45.0),
            "3.x",
            "lower-arm angle",
        ),  # SDK issue #14: "x=0,y=0,z=45 ... could not be reached"
        ((450.0, 0.0, 50.0), "4.x", "span"),
        ((220.0, 0.0, 185.0), "3.x", "upper-arm angle"),
        ((120.0, 0.0, 150.0), "4.x", "lower-arm angle"),
        ((90.0, 0.0, 0.0), "3.x", "minimum radius"),
        ((350.0, 0.0, 197.0), "4.x", "span"),  # SDK issue #6
    ],
)
def test_unreachable_targets_are_rejected_naming_the_rule(target: tuple, dialect: str, rule: str) -> None:
    with pytest.raises(UnreachableError, match=rule) as info:
        check_reachable(np.array(target), dialect)
    assert f"{target[0]:.2f}" in str(info.value)
    assert isinstance(info.value, ValueError)
    assert not is_reachable(np.array(target), dialect)


def test_v4_reaches_inside_the_v3_minimum_radius() -> None:
    assert is_reachable((90.0, 0.0, 0.0), "4.x") and not is_reachable((90.0, 0.0, 0.0), "3.x")


def test_ik_rejects_non_finite_targets() -> None:
    with pytest.raises(UnreachableError):
        inverse_kinematics(np.array([np.nan, 0.0, 0.0]))


def test_segment_clearance_of_the_base_axis() -> None:
    assert not segment_clears_base((50, -150, 0), (50, 150, 0), 100)
    assert segment_clears_base((150, -150, 0), (150, 150, 0), 100)
