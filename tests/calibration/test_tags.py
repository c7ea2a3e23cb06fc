"""Tag detection on synthetic renders: sub-pixel centres in OpenCV's convention, ids, quality gate, lens."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from calibration.camera_model import LensDistortion, ProjectiveCameraModel
from calibration.tag_image import tag36h11_image
from calibration.tags import TagDetector
from tests.calibration.conftest import HEIGHT, TAG_ID, WIDTH, background, draw_tag, front_camera, top_camera

POSITIONS = [(200.0, 0.0, 100.0), (160.0, -110.0, 50.0), (290.0, 90.0, 150.0)]


@pytest.mark.parametrize("camera_factory", [top_camera, front_camera])
def test_tag_centre_matches_projection_of_tag_centre(camera_factory) -> None:
    camera = camera_factory()
    detector = TagDetector()
    for position in POSITIONS:
        centre = np.array(position)
        image = draw_tag(background(), camera, centre, yaw_deg=17.0)
        detections = detector.detect(image)
        assert [d.tag_id for d in detections] == [TAG_ID]
        tag = detections[0]
        assert np.linalg.norm(tag.center_px - camera.project(centre)[0]) < 0.3
        assert tag.corners_px.shape == (4, 2)
        assert tag.decision_margin > 50 and tag.hamming == 0
        assert tag.side_px > 20


def test_axis_aligned_tag_uses_opencv_pixel_convention() -> None:
    tag = tag36h11_image(7, pixels_per_bit=8)  # black square spans pixels 8..71, centre at 39.5
    image = cv2.cvtColor(np.pad(tag, 40, constant_values=255), cv2.COLOR_GRAY2RGB)
    found = TagDetector().detect_id(image, 7)
    assert found is not None
    np.testing.assert_allclose(found.center_px, [79.5, 79.5], atol=0.05)
    np.testing.assert_allclose(np.sort(found.corners_px[:, 0]), [47.5, 47.5, 111.5, 111.5], atol=0.1)


def test_no_tag_wrong_id_and_duplicates() -> None:
    detector = TagDetector()
    camera = top_camera()
    assert detector.detect(background()) == []
    image = draw_tag(background(), camera, np.array([200.0, 0.0, 80.0]), tag_id=3)
    assert detector.detect_id(image, TAG_ID) is None
    assert detector.detect_id(image, 3) is not None
    twice = draw_tag(image, camera, np.array([200.0, 120.0, 80.0]), tag_id=3)
    assert detector.detect_id(twice, 3) is None  # ambiguous: two tags with one id


def test_decision_margin_gate_drops_weak_detections() -> None:
    image = draw_tag(background(), top_camera(), np.array([200.0, 0.0, 80.0]))
    low_contrast = (128 + (image.astype(np.int16) - 128) // 12).astype(np.uint8)
    assert TagDetector(min_decision_margin=0.0).detect(low_contrast)
    assert TagDetector(min_decision_margin=50.0).detect(low_contrast) == []


def test_undistortion_with_known_lens_gives_raw_pixel_centres() -> None:
    camera = front_camera()
    lens = LensDistortion(camera.camera_matrix, np.array([-0.3, 0.1, 0.0, 0.0, 0.0]))
    model = ProjectiveCameraModel(camera.projection, lens)
    centre = np.array([150.0, 150.0, 40.0])  # far from the image centre, where distortion is large
    ideal = draw_tag(background(), camera, centre)
    # Distort the ideal render: every raw pixel looks up where its ideal position is.
    grid = np.stack(np.meshgrid(np.arange(WIDTH), np.arange(HEIGHT)), axis=-1).reshape(-1, 2).astype(float)
    maps = lens.undistort_pixels(grid).reshape(HEIGHT, WIDTH, 2).astype(np.float32)
    raw = cv2.remap(ideal, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR, borderValue=(150, 150, 145))
    truth = model.project(centre)
    with_lens = TagDetector(lens=lens).detect_id(raw, TAG_ID)
    assert with_lens is not None
    assert np.linalg.norm(with_lens.center_px - truth) < 0.5


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="quad_decimate"):
        TagDetector(quad_decimate=0.5)


@pytest.mark.parametrize("upsample", [2, 3])
def test_upsampled_detection_reports_frame_pixels(upsample: int) -> None:
    camera = front_camera()
    centre = np.array([230.0, 40.0, 70.0])
    image = draw_tag(background(), camera, centre)
    tag = TagDetector(upsample=upsample).detect_id(image, TAG_ID)
    assert tag is not None
    assert np.linalg.norm(tag.center_px - camera.project(centre)[0]) < 0.3
    with pytest.raises(ValueError, match="upsample"):
        TagDetector(upsample=0)
