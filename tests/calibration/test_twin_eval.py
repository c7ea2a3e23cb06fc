"""The twin's side of the on-table check and of the localisation figures (``calibration.twin_eval``): the cube is
put down where the arm's true tip is when it reports the spot, and the frame after a placement shows the cube
there, not where it was, on a realistic twin whose top camera lags 129 ms (seed 1)."""

import numpy as np
import pytest

import sim_twin
from calibration.target import TargetDetector
from calibration.twin_eval import TwinCubePlacer
from sim_twin.realism import RealismConfig


@pytest.fixture(scope="module")
def lagging_twin():
    twin = sim_twin.UArmTwin(sim_twin.TwinConfig(fast_render=True, realism=RealismConfig()), seed=1)
    assert twin.camera_latency_s("top") > 0.12  # longer than the cube takes to come to rest
    yield twin
    twin.close()


def test_the_cube_lands_under_the_true_tip_of_an_arm_that_reports_the_spot(lagging_twin) -> None:
    placer = TwinCubePlacer(lagging_twin)
    error = lagging_twin.arm_error_mm()  # reported - true, of the arm that puts the cube down now
    believed = placer.place_cube_at(230.0, 20.0)
    assert np.linalg.norm(error[:2]) > 1.0
    np.testing.assert_allclose(believed[:2], [230.0, 20.0])
    # Reported tip at the spot -> true tip (and the cube released under it) at spot - error.
    np.testing.assert_allclose(lagging_twin.cube_position_mm()[:2], [230.0 - error[0], 20.0 - error[1]], atol=0.3)


def test_the_frame_after_a_placement_shows_the_cube_where_it_was_placed(lagging_twin) -> None:
    placer, detector = TwinCubePlacer(lagging_twin), TargetDetector()
    for x, y in ((190.0, 70.0), (260.0, -60.0), (210.0, 40.0)):
        placer.place_cube_at(x, y)
        seen = detector.detect(lagging_twin.render("top"))
        assert seen.found, seen.reason
        truth = np.array(lagging_twin.project_mm("top", lagging_twin.cube_position_mm()))
        assert np.linalg.norm(seen.centroid_px - truth) < 4.0, (x, y, seen.centroid_px, truth)
