"""Intrinsics from rendered ChArUco views (known lens), the printable board and the intrinsics files."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from calibration.errors import CalibrationError, CalibrationFileError
from calibration.intrinsics import (
    BoardDetector,
    CharucoSpec,
    Coverage,
    fit_intrinsics,
    load_intrinsics,
    save_intrinsics,
    write_board_png,
)
from calibration.simulated import random_board_poses, render_board_view, webcam_top_camera
from sim_twin.calibration_twin import calibration_twin


@pytest.fixture(scope="module")
def views():
    spec = CharucoSpec()
    camera = webcam_top_camera(-0.3)
    rng = np.random.default_rng(0)
    board = spec.image(3.0)
    detector = BoardDetector(spec)
    coverage = Coverage((640, 480))
    found = []
    for rvec, tvec in random_board_poses(rng, 14, spec.size_mm, (320.0, 480.0), camera.camera_matrix):
        view = detector.detect(render_board_view(board, 3.0, camera.camera_matrix, camera.dist_coeffs, rvec, tvec,
                                                 rng=rng))
        if view is not None:
            found.append(view)
            coverage.add(view)
    return spec, camera, found, coverage


def test_fit_recovers_a_strongly_distorted_lens(views) -> None:
    spec, camera, found, coverage = views
    assert len(found) >= 12 and coverage.covered >= 10, coverage.render()
    result = fit_intrinsics(found, (640, 480), "top", spec)
    assert result.rms_px < 0.5
    np.testing.assert_allclose(result.lens.camera_matrix, camera.camera_matrix, rtol=0.01, atol=2.0)
    assert result.lens.dist_coeffs[0] == pytest.approx(-0.3, abs=0.02)
    with pytest.raises(CalibrationError, match="board views, need at least"):
        fit_intrinsics(found[:3], (640, 480), "top", spec)


def test_intrinsics_files_round_trip_and_refuse_mismatches(views, tmp_path) -> None:
    spec, _, found, _ = views
    result = fit_intrinsics(found, (640, 480), "top", spec, camera_id="usb-1.2")
    path = save_intrinsics(result, tmp_path / "robot_top_intrinsics.yaml")
    loaded = load_intrinsics(path, camera="top", image_size=(640, 480))
    np.testing.assert_allclose(loaded.lens.dist_coeffs, result.lens.dist_coeffs)
    assert loaded.camera_id == "usb-1.2" and loaded.board == spec
    with pytest.raises(CalibrationFileError, match="fitted at 640x480 but frames are 320x240"):
        load_intrinsics(path, image_size=(320, 240))
    with pytest.raises(CalibrationFileError, match="not 'front'"):
        load_intrinsics(path, camera="front")


def test_printable_board_states_its_real_size(tmp_path) -> None:
    spec = CharucoSpec()
    path = write_board_png(spec, tmp_path / "board.png", dpi=200, margin_mm=10.0)
    data = path.read_bytes()
    at = data.index(b"pHYs")
    ppm_x, ppm_y, unit = struct.unpack(">IIB", data[at + 4 : at + 13])
    assert unit == 1 and ppm_x == ppm_y == round(200 / 25.4 * 1000)
    import cv2

    image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    width_mm = image.shape[1] / (ppm_x / 1000)
    assert width_mm == pytest.approx(spec.size_mm[0] + 20.0, abs=0.5)
    assert BoardDetector(spec).detect(image) is not None
    with pytest.raises(ValueError, match="marker_mm"):
        CharucoSpec(marker_mm=40.0)


def test_sslrl_calibrate_board_and_twin_intrinsics(tmp_path, capsys) -> None:
    from sslrl.cli import main

    assert main(["calibrate", "board", "--out", str(tmp_path / "board.png"), "--dpi", "150"]) == 0
    assert "board 210 x 150 mm" in capsys.readouterr().out
    assert main(["calibrate", "intrinsics", "--camera", "top", "--twin", "--views", "10", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "coverage" in out and "RMS" in out
    saved = load_intrinsics(tmp_path / "twin_top_intrinsics.yaml", camera="top", image_size=(640, 480))
    assert saved.rms_px < 0.5
    from sim_twin import TwinConfig, UArmTwin
    from sim_twin.realism import RealismConfig

    truth = UArmTwin(TwinConfig(fast_render=True, realism=RealismConfig()), seed=0).camera_lens("top")
    grid = np.array([[u, v] for u in (10.0, 320.0, 630.0) for v in (10.0, 240.0, 470.0)])
    # The fitted lens bends the image like the twin's own lens, to a fraction of a pixel, corners included.
    np.testing.assert_allclose(saved.lens.undistort_pixels(grid), truth.undistort_pixels(grid), atol=1.0)
    assert main(["calibrate", "board", "--out", str(tmp_path / "b.png"), "--marker-mm", "40"]) == 2


def test_a_wrong_board_names_its_cause(tmp_path, capsys, monkeypatch) -> None:
    from calibration import intrinsics_cli
    from calibration.intrinsics_cli import WRONG_BOARD, intrinsics_main

    # The camera shows the printed 7x5 board whatever the command is told: told 8x6, it sees the markers and never
    # the board's corners; told another dictionary, nothing.
    render = intrinsics_cli._twin_frames
    monkeypatch.setattr(intrinsics_cli, "_twin_frames", lambda camera, _spec, *a: render(camera, CharucoSpec(), *a))
    argv = ["--camera", "top", "--twin", "--views", "3", "--out", str(tmp_path), "--squares", "8x6"]
    assert intrinsics_main(argv, calibration_twin) == 1
    err = capsys.readouterr().err
    assert WRONG_BOARD in err and "no board view in 12 frames" in err, err
    assert intrinsics_main([*argv[:-2], "--dictionary", "DICT_4X4_50"], calibration_twin) == 1
    assert "no marker of DICT_4X4_50 in 12 frames" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


def test_collection_reports_progress_every_second() -> None:
    from calibration.intrinsics_cli import ViewTally, _twin_frames, collect_views

    spec = CharucoSpec()
    ticks = iter(np.arange(0.0, 100.0, 0.4))  # a frame every 0.4 s
    lines, tally = [], ViewTally()
    frames = _twin_frames("top", spec, 640, 480, 0, 8, calibration_twin)
    views, coverage = collect_views(frames, BoardDetector(spec), (640, 480), 20, log=lines.append,
                                    clock=lambda: next(ticks), tally=tally)
    progress = [line for line in lines if " views from " in line]
    assert len(progress) == 2  # 8 frames over 3.2 s: a line at 1.2 s and at 2.4 s
    assert progress[0].startswith("1 s: ") and "board still missing at" in progress[-1], progress
    assert any(cell in progress[-1] for cell in coverage.missing()), progress
    assert tally.frames == 8 and tally.board_frames >= len(views) > 0
