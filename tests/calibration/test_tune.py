"""`sslrl target tune`: HSV bounds proposed from a pixel box find the cube, whatever its colour."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from calibration.target import TargetDetector, TargetDetectorConfig
from calibration.tune import propose_hsv, tune_main
from tests.calibration.conftest import background, draw_cube, top_camera


@pytest.mark.parametrize("rgb", [(200, 25, 20), (190, 30, 170), (220, 150, 20)])
def test_proposal_marks_the_cube_and_nothing_else(rgb) -> None:
    camera = top_camera()
    image = draw_cube(background(seed=1), camera, np.array([230.0, 40.0, 12.5]), 25.0, rgb=rgb)
    centre = camera.project(np.array([230.0, 40.0, 12.5]))[0]
    box = (int(centre[0]) - 20, int(centre[1]) - 20, 40, 40)
    proposal = propose_hsv(image, box)
    assert proposal.box_fraction > 0.3 and proposal.outside_pixels == 0
    assert np.linalg.norm(np.array(proposal.detected_centroid_px) - centre) < 1.5
    # The proposal still finds the cube at 30% less light.
    darker = draw_cube(background(seed=2, light=0.7), camera, np.array([230.0, 40.0, 12.5]), 25.0, rgb=rgb,
                       light=0.7)
    assert TargetDetector(TargetDetectorConfig(hsv=proposal.hsv)).detect(darker).found
    if rgb == (200, 25, 20):  # red: the hue interval wraps around 0
        assert proposal.hsv.hue[0] > proposal.hsv.hue[1]
    assert proposal.yaml().startswith("target:\n  hsv_hue: [")


def test_cli_prints_yaml_and_refuses_bad_boxes(tmp_path, capsys) -> None:
    camera = top_camera()
    image = draw_cube(background(), camera, np.array([220.0, 0.0, 12.5]), 25.0)
    path = tmp_path / "top.png"
    cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR))
    u, v = camera.project(np.array([220.0, 0.0, 12.5]))[0]
    assert tune_main(["--image", str(path), "--box", f"{int(u) - 20},{int(v) - 20},40,40"]) == 0
    out = capsys.readouterr().out
    assert "hsv_hue" in out and "hsv_saturation" in out and "hsv_value" in out
    assert tune_main(["--image", str(path), "--box", "630,470,40,40"]) == 2
    assert "not inside" in capsys.readouterr().err
    assert tune_main(["--image", str(path), "--box", "10,10,20,20"]) == 2  # grey table only
    assert tune_main(["--image", str(tmp_path / "missing.png"), "--box", "1,1,2,2"]) == 2
