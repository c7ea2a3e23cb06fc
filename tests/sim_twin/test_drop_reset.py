import numpy as np

from sim_twin import UArmTwin
from uarm.reset_routine import Box, DropResetConfig, pick_and_drop


def test_fifty_drops_land_spread_out_inside_the_workspace_and_on_the_table(fresh_twin: UArmTwin) -> None:
    config = DropResetConfig()
    rng = np.random.default_rng(7)
    start = np.array([200.0, 0.0, 130.0])
    landings = []
    for _ in range(50):
        result = pick_and_drop(
            fresh_twin,
            fresh_twin.cube_position_mm,
            rng,
            start,
            fresh_twin.table_height_mm,
            fresh_twin.cube_size_mm,
            config,
        )
        assert result.success, result.reason
        cube = fresh_twin.cube_position_mm()
        assert config.accepted_xy.contains(cube)
        # On the table: resting at a face's half height (any face, it may tumble), never fallen off.
        assert abs(cube[2] - fresh_twin.cube_size_mm / 2) < 1.5
        landings.append(cube[:2])
        np.testing.assert_allclose(fresh_twin.position_mm(), start, atol=0.5)
    landings = np.array(landings)
    assert landings.std(axis=0).min() > 15.0
    # Spread over the release area: every quadrant of it gets cubes.
    centre = np.mean([config.release_xy.low, config.release_xy.high], axis=0)
    quadrants = {(bool(x > centre[0]), bool(y > centre[1])) for x, y in landings}
    assert len(quadrants) == 4


def test_a_failed_reset_counts_the_attempts_it_made_and_why_each_failed(fresh_twin: UArmTwin) -> None:
    start = np.array([200.0, 0.0, 130.0])
    args = (fresh_twin, fresh_twin.cube_position_mm, np.random.default_rng(3), start, fresh_twin.table_height_mm,
            fresh_twin.cube_size_mm)
    # An accepted area no drop can reach: every attempt is made and fails for that reason.
    result = pick_and_drop(*args, DropResetConfig(max_attempts=2, accepted_xy=Box((0.0, 0.0), (1.0, 1.0))))
    assert not result.success and result.attempts == 2
    assert result.failed_attempts == ("the cube landed outside the accepted area",) * 2
    # A cube outside the pickable area: the reset gives up before its first attempt and says 0, not max_attempts.
    result = pick_and_drop(*args, DropResetConfig(max_attempts=4, pickable_xy=Box((0.0, 0.0), (1.0, 1.0))))
    assert not result.success and result.attempts == 0 and result.failed_attempts == ()
    assert "outside the pickable area" in result.reason
