"""Debug overlays on a twin render: pixel checks of the cube box, the move box, the banner and the tag."""

from __future__ import annotations

import numpy as np
import pytest

from calibration import overlays
from calibration.storage import load_calibration
from calibration.tags import TagDetector
from calibration.target import TargetDetector
from sim_twin import UArmTwin
from sim_twin.config import TwinConfig
from sslrl.bringup.doctor import ROOT

MOVE_MIN_MM, MOVE_MAX_MM = (160.0, -110.0, 30.0), (280.0, 110.0, 140.0)


@pytest.fixture(scope="module")
def twin():
    twin = UArmTwin(TwinConfig(fast_render=True), seed=0)
    twin.place_cube(230.0, 0.0)
    twin.move_to(np.array([200.0, 0.0, 130.0]))
    return twin


def test_target_overlay_draws_the_cube_the_move_box_and_the_reward(twin):
    image = twin.render("top")
    detection = TargetDetector().detect(image)
    assert detection.found
    model = load_calibration(ROOT / "config" / "calibration" / "twin_top.yaml", camera="top").model
    box_px = overlays.project_box(model, MOVE_MIN_MM, MOVE_MAX_MM)
    out = overlays.draw_target(image, detection, box_px, distance_mm=42.5, reward=-0.001, success=False)
    assert out.shape == image.shape and out.dtype == np.uint8
    assert not np.array_equal(out, image) and image is not out
    colour = np.array(overlays.BBOX_COLOUR)
    x, y, w, h = detection.bbox
    assert (out[y + h // 2, x] == colour).all() and (out[y + h // 2, x + w - 1] == colour).all()  # bbox sides
    cx, cy = (int(round(v)) for v in detection.centroid_px)
    assert (out[cy, cx] == colour).all()  # the centroid marker
    # The move box: the midpoint of one of its edges, away from the banner, carries the box colour.
    corners = np.round(box_px).astype(int)
    a, b = max(((i, j) for i, j in overlays._EDGES), key=lambda e: min(corners[e[0]][1], corners[e[1]][1]))
    mid = (corners[a] + corners[b]) // 2
    patch = out[mid[1] - 1:mid[1] + 2, mid[0] - 1:mid[0] + 2].reshape(-1, 3)
    assert any((p == overlays.BOX_COLOUR).all() for p in patch)
    # The banner: black bands with white text across the top.
    band = out[: 2 * overlays.BANNER_HEIGHT_PX]
    assert (band == overlays.TEXT_COLOUR).all(axis=-1).sum() > 100
    assert (band == 0).all(axis=-1).mean() > 0.7
    none = overlays.draw_target(image, None)
    assert (none[: overlays.BANNER_HEIGHT_PX] == overlays.TEXT_COLOUR).all(axis=-1).sum() > 20


def test_text_differs_with_the_reward(twin):
    image = twin.render("top")
    a = overlays.draw_target(image, None, distance_mm=10.0, reward=1.0, success=True)
    b = overlays.draw_target(image, None, distance_mm=90.0, reward=-0.001, success=False)
    top = slice(overlays.BANNER_HEIGHT_PX, 2 * overlays.BANNER_HEIGHT_PX)
    assert not np.array_equal(a[top], b[top])
    assert np.array_equal(a[2 * overlays.BANNER_HEIGHT_PX:], b[2 * overlays.BANNER_HEIGHT_PX:])


def test_tag_overlay_draws_the_detected_tag(twin):
    image = twin.render("top")
    tag = TagDetector(upsample=2).detect_id(image, 0)
    assert tag is not None
    out = overlays.draw_tag(image, tag, "top")
    colour = np.array(overlays.TAG_COLOUR)
    for corner in np.round(tag.corners_px).astype(int):
        patch = out[corner[1] - 1:corner[1] + 2, corner[0] - 1:corner[0] + 2].reshape(-1, 3)
        assert any((p == colour).all() for p in patch), corner
    cx, cy = (int(round(v)) for v in tag.center_px)
    assert (out[cy, cx] == colour).all()
    missing = overlays.draw_tag(image, None, "top")
    assert (missing[: overlays.BANNER_HEIGHT_PX] == overlays.TEXT_COLOUR).all(axis=-1).sum() > 20
