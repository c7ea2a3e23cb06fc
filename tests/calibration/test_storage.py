"""Saved calibrations round-trip and loading refuses another version, image size, camera or a broken file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from calibration.camera_model import LensDistortion, ProjectiveCameraModel, ResidualStats
from calibration.errors import CalibrationFileError
from calibration.storage import (
    FORMAT_VERSION,
    CalibrationQuality,
    CameraCalibration,
    load_calibration,
    save_calibration,
    utc_now_iso,
)
from tests.calibration.conftest import front_camera


def make_calibration(lens: LensDistortion | None = None) -> CameraCalibration:
    stats = ResidualStats(count=30, rms=0.2, mean=0.15, median=0.1, max=0.6)
    quality = CalibrationQuality(
        points_collected=40,
        points_used=30,
        outliers_rejected=0,
        heldout_points=10,
        heldout_rejected=0,
        reprojection_px=stats,
        heldout_px=stats,
        heldout_mm=ResidualStats(10, 0.5, 0.4, 0.3, 1.2),
    )
    return CameraCalibration(
        camera="front",
        image_size=(640, 480),
        model=ProjectiveCameraModel(front_camera().projection, lens),
        quality=quality,
        tag_id=0,
        tag_offset_mm=(0.0, 0.0, 25.0),
        created_utc=utc_now_iso(),
        source="test",
    )


def test_save_and_load_round_trip(tmp_path: Path) -> None:
    lens = LensDistortion(front_camera().camera_matrix, np.array([-0.1, 0.01, 0.0, 0.0, 0.0]))
    for original in (make_calibration(), make_calibration(lens)):
        path = save_calibration(original, tmp_path / "sub" / "front.yaml")
        loaded = load_calibration(path, camera="front", image_size=(640, 480))
        np.testing.assert_allclose(loaded.model.projection, original.model.projection)
        assert loaded.quality == original.quality
        assert (loaded.camera, loaded.image_size, loaded.tag_offset_mm) == (
            "front",
            (640, 480),
            (0.0, 0.0, 25.0),
        )
        assert loaded.created_utc == original.created_utc
        if original.model.lens is None:
            assert loaded.model.lens is None
        else:
            np.testing.assert_allclose(loaded.model.lens.dist_coeffs, lens.dist_coeffs)
        point = np.array([210.0, 30.0, 40.0])
        np.testing.assert_allclose(loaded.model.project(point), original.model.project(point))


def edited(tmp_path: Path, edit) -> Path:
    path = save_calibration(make_calibration(), tmp_path / "front.yaml")
    doc = yaml.safe_load(path.read_text())
    edit(doc)
    path.write_text(yaml.safe_dump(doc))
    return path


def test_other_version_is_refused(tmp_path: Path) -> None:
    path = edited(tmp_path, lambda d: d.update(version=FORMAT_VERSION + 1))
    with pytest.raises(CalibrationFileError, match="version 2 is not the supported version 1.*recalibrate"):
        load_calibration(path)


def test_other_image_size_or_camera_is_refused(tmp_path: Path) -> None:
    path = save_calibration(make_calibration(), tmp_path / "front.yaml")
    with pytest.raises(CalibrationFileError, match="made at 640x480, but frames are 320x240"):
        load_calibration(path, image_size=(320, 240))
    with pytest.raises(CalibrationFileError, match="camera 'front', not 'top'"):
        load_calibration(path, camera="top")
    with pytest.raises(CalibrationFileError, match="recalibrate at this resolution"):
        load_calibration(path).check_image_size(1280, 720)


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: d.pop("camera"), "missing field 'camera'"),
        (lambda d: d.update(format="something-else"), "format"),
        (lambda d: d["image_size"].update(width="640"), "must be an integer"),
        (lambda d: d["image_size"].update(width=0), "positive"),
        (lambda d: d.update(created_utc="yesterday"), "ISO 8601"),
        (lambda d: d["model"].update(projection=[[1, 2, 3]]), "shape \\(3, 4\\)"),
        (lambda d: d["model"].update(type="homography"), "model type"),
        (lambda d: d["quality"].pop("heldout_mm"), "quality lacks 'heldout_mm'"),
        (lambda d: d["quality"]["reprojection_px"].update(rms="low"), "must be a number"),
        (lambda d: d["tag"].update(offset_mm=[0, 0]), "offset_mm"),
    ],
)
def test_malformed_files_are_refused(tmp_path: Path, edit, message: str) -> None:
    with pytest.raises(CalibrationFileError, match=message):
        load_calibration(edited(tmp_path, edit))


def test_missing_and_unparsable_files(tmp_path: Path) -> None:
    with pytest.raises(CalibrationFileError, match="no calibration file .*sslrl calibrate"):
        load_calibration(tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("camera: [unclosed")
    with pytest.raises(CalibrationFileError, match="not valid YAML"):
        load_calibration(bad)
    bad.write_text("- just\n- a list\n")
    with pytest.raises(CalibrationFileError, match="mapping"):
        load_calibration(bad)
