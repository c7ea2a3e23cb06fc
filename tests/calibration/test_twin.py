"""The issue's targets on the MuJoCo twin, on smaller sets than the benchmark (which uses 100 of each)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

sim_twin = pytest.importorskip("sim_twin", reason="the MuJoCo twin (sim_twin) is not importable")

from calibration.cli import calibrate_twin_main, run_twin_calibration  # noqa: E402
from calibration.routine import PoseGrid  # noqa: E402
from calibration.storage import load_calibration  # noqa: E402
from calibration.tags import TagDetector  # noqa: E402
from calibration.target import TargetLocator  # noqa: E402
from calibration.twin_eval import count_false_detections, measure_localisation  # noqa: E402
from sim_twin.calibration_twin import calibration_twin  # noqa: E402

# The CLI's default grid (5 x 5 x 4 heights): the front camera sees the flat tag at a grazing angle and
# detects it in only about 40% of the poses, so a smaller grid leaves it under the minimum point count.
GRID = PoseGrid()


@pytest.fixture(scope="module")
def twin():
    return sim_twin.UArmTwin(config=sim_twin.TwinConfig(fast_render=True), seed=0)


@pytest.fixture(scope="module")
def calibration_run(twin):
    return run_twin_calibration(
        twin,
        ["top", "front"],
        GRID,
        sim_twin.TAG_ID,
        sim_twin.TAG_OFFSET_MM,
        seed=0,
        show_progress=False,
        detector=TagDetector(upsample=2),
    )


@pytest.mark.slow
def test_calibration_meets_held_out_targets(calibration_run) -> None:
    assert not calibration_run.refused, calibration_run.refused
    for name, calibration in calibration_run.calibrations.items():
        q = calibration.quality
        assert q.heldout_points >= 4, name
        assert q.heldout_mm.mean <= 2.0 and q.heldout_mm.max <= 5.0, (name, q.heldout_mm)


def test_fitted_map_agrees_with_ground_truth_projection(twin, calibration_run) -> None:
    rng = np.random.default_rng(1)
    points = np.column_stack([rng.uniform(160, 290, 20), rng.uniform(-120, 120, 20), rng.uniform(0, 200, 20)])
    for name, calibration in calibration_run.calibrations.items():
        truth = np.array([twin.project_mm(name, p, 640, 480) for p in points])
        fitted = calibration.model.project(points)
        assert np.abs(fitted - truth).max() < 1.0, name
        # Round trip pixel -> 3-D at the known height -> pixel through the fitted map.
        back = calibration.model.back_project_at_height(fitted, points[:, 2])
        np.testing.assert_allclose(calibration.model.project(back), fitted, atol=1e-6)


@pytest.mark.parametrize("light", [1.0, 0.7, 1.3])
def test_cube_localisation_and_no_false_detections(twin, calibration_run, light: float) -> None:
    locator = TargetLocator.for_cube(
        calibration_run.calibrations["top"].model, twin.table_height_mm, twin.cube_size_mm
    )
    twin.set_light_scale(light)
    try:
        report = measure_localisation(twin, locator, "top", placements=8, seed=int(light * 10))
        false = count_false_detections(twin, locator, "top", scenes=5, seed=int(light * 10))
    finally:
        twin.set_light_scale(1.0)
    assert report.detected == report.placements
    assert report.max_error_mm <= 5.0, report.errors_mm
    assert false == 0


def test_cli_writes_loadable_calibrations(tmp_path: Path, capsys) -> None:
    argv = [
        "--cameras",
        "top",
        "--out",
        str(tmp_path),
        "--grid",
        "4x3",
        "--heights",
        "30,90,150",
        "--fast-render",
    ]
    assert calibrate_twin_main(argv, calibration_twin) == 0
    out = capsys.readouterr().out
    assert "camera top" in out and "held-out" in out and "points used" in out
    loaded = load_calibration(tmp_path / "twin_top.yaml", camera="top", image_size=(640, 480))
    assert loaded.quality.heldout_mm.max <= 5.0
    assert calibrate_twin_main(["--cameras", "side", "--out", str(tmp_path)], calibration_twin) == 2


@pytest.mark.slow
def test_realistic_twin_calibrates_through_its_fitted_lens(tmp_path: Path) -> None:
    """The realistic twin end to end: intrinsics from rendered board views, then the tag routine with that
    lens model, the on-table check, and the cube located against the twin's ground truth."""
    from calibration.intrinsics_cli import intrinsics_main
    from sim_twin.realism import RealismConfig

    argv = ["--camera", "top", "--twin", "--views", "10", "--out", str(tmp_path)]
    assert intrinsics_main(argv, calibration_twin) == 0
    argv = ["--cameras", "top", "--out", str(tmp_path), "--grid", "4x3", "--heights", "30,90,150", "--fast-render",
            "--realism"]
    assert calibrate_twin_main(argv, calibration_twin) == 0
    calibration = load_calibration(tmp_path / "twin_top.yaml", camera="top", image_size=(640, 480))
    q = calibration.quality
    assert calibration.model.lens is not None and q.on_table_mm is not None
    assert q.heldout_mm.count == q.heldout_points + q.heldout_rejected
    assert q.on_table_mm.mean <= 3.5 and q.on_table_mm.max <= 7.0
    twin = sim_twin.UArmTwin(sim_twin.TwinConfig(fast_render=True, realism=RealismConfig()), seed=0)
    locator = TargetLocator.for_cube(calibration.model, twin.table_height_mm, twin.cube_size_mm)
    report = measure_localisation(twin, locator, "top", placements=6, seed=5)
    assert report.detected == report.placements and report.mean_error_mm <= 3.0, report.errors_mm
