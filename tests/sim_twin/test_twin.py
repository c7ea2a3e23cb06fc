import cv2
import numpy as np
import pytest
from pyapriltags import Detector

from sim_twin import PUMP_HOLDING, PUMP_OFF, PUMP_ON_EMPTY, TAG_ID, TAG_OFFSET_MM, UArmTwin, UnreachableError
from sim_twin.reacher_task import ReacherConfig, ReacherTask


def test_move_to_reaches_the_target_and_reports_physics(fresh_twin: UArmTwin) -> None:
    target = np.array([250.0, 60.0, 80.0])
    start_time = fresh_twin.time_s
    fresh_twin.move_to(target, speed_mm_per_s=150.0)
    assert np.linalg.norm(fresh_twin.position_mm() - target) < 0.5
    # The move takes at least distance / speed of simulated time: the speed limit holds.
    assert fresh_twin.time_s - start_time >= np.linalg.norm(target - (200.0, 0.0, 150.0)) / 150.0
    angles = fresh_twin.joint_angles_deg()
    assert angles.shape == (3,) and 90.0 < angles[0] < 180.0  # base turned left (+y)
    np.testing.assert_allclose(fresh_twin.tag_center_mm(), fresh_twin.position_mm() + TAG_OFFSET_MM, atol=0.5)


def test_unreachable_move_is_rejected_before_moving(fresh_twin: UArmTwin) -> None:
    before = fresh_twin.position_mm().copy()
    with pytest.raises(UnreachableError, match="x < 0"):
        fresh_twin.move_to((-50.0, 0.0, 100.0))
    assert not fresh_twin.is_reachable((-50.0, 0.0, 100.0))
    fresh_twin.step(50)
    np.testing.assert_allclose(fresh_twin.position_mm(), before, atol=0.05)


@pytest.mark.parametrize("camera", ["top", "front"])
def test_cameras_render_non_blank_images_at_any_size(twin: UArmTwin, camera: str) -> None:
    for width, height in ((640, 480), (100, 100)):
        image = twin.render(camera, width, height)
        assert image.shape == (height, width, 3) and image.dtype == np.uint8
        assert image.std() > 10.0
    with pytest.raises(ValueError, match="unknown camera"):
        twin.render("side")


def test_small_render_equals_the_resized_native_image(twin: UArmTwin) -> None:
    native = cv2.resize(twin.render("top"), (100, 100), interpolation=cv2.INTER_AREA)
    assert np.abs(native.astype(int) - twin.render("top", 100, 100)).mean() < 3.0


def test_apriltag_is_found_over_a_grid_of_arm_poses(fresh_twin: UArmTwin) -> None:
    detector = Detector(families="tag36h11")
    box = ReacherTask(ReacherConfig()).tip_box(fresh_twin)
    for x in np.linspace(box.low[0], box.high[0], 3):
        for y in np.linspace(box.low[1], box.high[1], 3):
            for z in (box.low[2], box.high[2]):
                fresh_twin.move_to((x, y, z), speed_mm_per_s=250.0)
                gray = cv2.cvtColor(fresh_twin.render("top"), cv2.COLOR_RGB2GRAY)
                found = [d for d in detector.detect(gray) if d.tag_id == TAG_ID]
                assert found, f"tag not found with the tip at {(x, y, z)}"
                # pyapriltags puts pixel centres at +0.5; the projection uses OpenCV's integer centres.
                u, v = fresh_twin.project_mm("top", fresh_twin.tag_center_mm())
                assert np.hypot(found[0].center[0] - 0.5 - u, found[0].center[1] - 0.5 - v) < 1.5


def test_camera_matrix_scales_with_the_image_size(twin: UArmTwin) -> None:
    point = twin.cube_position_mm()
    u_native, v_native = twin.project_mm("front", point)
    u_small, v_small = twin.project_mm("front", point, 100, 100)
    assert u_small == pytest.approx((u_native + 0.5) * 100 / 640 - 0.5, abs=1e-6)
    assert v_small == pytest.approx((v_native + 0.5) * 100 / 480 - 0.5, abs=1e-6)
    assert twin.camera_matrix("top").shape == (3, 4)


def test_cube_placement_hiding_and_light(fresh_twin: UArmTwin) -> None:
    fresh_twin.place_cube(240.0, -40.0, yaw_deg=30.0)
    rest_z = fresh_twin.table_height_mm + fresh_twin.cube_size_mm / 2
    np.testing.assert_allclose(fresh_twin.cube_position_mm(), (240.0, -40.0, rest_z), atol=1e-6)
    u, v = fresh_twin.project_mm("top", fresh_twin.cube_position_mm() + (0, 0, fresh_twin.cube_size_mm / 2))
    red = fresh_twin.render("top")[int(round(v)), int(round(u))]
    assert red[0] > 150 and red[1] < 80
    fresh_twin.hide_cube()
    hidden = fresh_twin.render("top")
    assert not ((hidden[..., 0] > 150) & (hidden[..., 1] < 60)).any()
    fresh_twin.show_cube(240.0, -40.0)
    base = fresh_twin.render("top").astype(float).mean()
    fresh_twin.set_light_scale(1.3)
    assert fresh_twin.render("top").astype(float).mean() > base + 5
    fresh_twin.set_light_scale(1.0)
    assert fresh_twin.settle(1.0)


def test_pick_lift_and_drop_with_pump_status_and_tip_switch(fresh_twin: UArmTwin) -> None:
    fresh_twin.place_cube(230.0, 20.0)
    top = fresh_twin.table_height_mm + fresh_twin.cube_size_mm
    fresh_twin.move_to((230.0, 20.0, top + 30.0), 200.0)
    assert not fresh_twin.tip_switch()
    fresh_twin.set_pump(True)
    assert fresh_twin.pump_status() == PUMP_ON_EMPTY
    fresh_twin.move_to((230.0, 20.0, top - 0.5), 60.0)
    fresh_twin.run_for(0.1)
    assert fresh_twin.tip_switch()
    assert fresh_twin.pump_status() == PUMP_HOLDING
    fresh_twin.move_to((210.0, -30.0, 110.0), 200.0)
    cube = fresh_twin.cube_position_mm()
    assert cube[2] > 80.0 and np.linalg.norm(cube[:2] - (210.0, -30.0)) < 3.0
    fresh_twin.set_pump(False)
    assert fresh_twin.pump_status() == PUMP_OFF
    assert fresh_twin.settle(3.0)
    assert fresh_twin.cube_position_mm()[2] == pytest.approx(fresh_twin.cube_size_mm / 2, abs=1.0)
