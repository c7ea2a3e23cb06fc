"""The arm places the cube for the calibration's on-table check (``uarm.cube_placer``), on the twin's physics:
the cube ends at the spot, the arm's belief is its centre, and a cube not found or not picked is one clear error."""

import numpy as np
import pytest

from sim_twin import UArmTwin
from uarm.backend import PUMP_OFF
from uarm.cube_placer import ArmCubePlacer, CubePlacementError, on_table_spots
from uarm.reset_routine import DropResetConfig

DETECT_MM = np.array([110.0, -190.0, 150.0])


def test_the_cube_is_placed_at_each_spot_and_the_arm_believes_where_it_is(fresh_twin: UArmTwin) -> None:
    located = []

    def locate():
        located.append(fresh_twin.cube_position_mm())
        return located[-1]

    placer = ArmCubePlacer(fresh_twin, locate, fresh_twin.table_height_mm, fresh_twin.cube_size_mm, DETECT_MM,
                           settle=lambda: fresh_twin.run_for(0.3))
    spots = on_table_spots(4, seed=2)
    assert all(DropResetConfig().accepted_xy.contains(s) for s in spots)
    for x, y in spots:
        believed = placer.place_cube_at(x, y)
        cube = fresh_twin.cube_position_mm()
        np.testing.assert_allclose(cube[:2], [x, y], atol=1.5)  # it rests where it was put down
        np.testing.assert_allclose(believed, cube, atol=1.5)  # and the arm knows it
        assert abs(cube[2] - fresh_twin.cube_size_mm / 2.0) < 1.0  # on the table, not tipped over
        np.testing.assert_allclose(fresh_twin.position_mm(), DETECT_MM, atol=1.0)  # out of the top camera's view
    assert len(located) == len(spots), "each pick is where the cube is seen (picking at the belief adds up errors)"
    assert fresh_twin.pump_status() == PUMP_OFF


def test_a_cube_not_found_or_not_picked_is_one_clear_error(fresh_twin: UArmTwin) -> None:
    args = (fresh_twin.table_height_mm, fresh_twin.cube_size_mm, DETECT_MM)
    with pytest.raises(CubePlacementError, match="not found"):
        ArmCubePlacer(fresh_twin, lambda: None, *args).place_cube_at(220.0, 30.0)
    beside = fresh_twin.cube_position_mm() + [0.0, 60.0, 0.0]  # a wrong location: nothing under the cup
    with pytest.raises(CubePlacementError, match="did not seal"):
        ArmCubePlacer(fresh_twin, lambda: beside, *args).place_cube_at(220.0, 30.0)
    assert fresh_twin.pump_status() == PUMP_OFF
