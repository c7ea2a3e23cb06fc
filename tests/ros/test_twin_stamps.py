"""The twin node stamps each frame with the wall time at which the oldest state it may show was current, so a
frame stamped after a moment shows the scene after it (what the calibration's on-table check and the reset rely
on: "the first frame stamped after the settle"), also when the loaded machine runs the twin slower than real
time. The realistic twin's seed 1: top camera 129 ms late."""

import numpy as np

import sim_twin
from calibration.target import TargetDetector
from ros_nodes.twin_node import TwinWorld
from sim_twin.realism import RealismConfig

WALL_PER_SIM = 3  # a loaded machine: three wall seconds per simulated one


def test_a_frame_stamped_after_a_change_shows_it_on_a_twin_slower_than_real_time() -> None:
    twin = sim_twin.UArmTwin(sim_twin.TwinConfig(fast_render=True, realism=RealismConfig()), seed=1)
    wall = [10**18]
    world, detector = TwinWorld(twin, wall_clock_ns=lambda: wall[0]), TargetDetector()

    def advance(seconds: float) -> None:  # what the physics thread does, with the wall clock running 3x
        for _ in range(round(seconds / 0.01)):
            twin.run_for(0.01)
            wall[0] += int(0.01 * WALL_PER_SIM * 1e9)
            world.clock.record(twin.time_s, wall[0])

    twin.place_cube(190.0, 70.0)
    advance(0.5)
    twin.place_cube(260.0, -60.0)
    changed_ns = wall[0]  # the moment the scene changed, on the stamps' clock
    new = np.array(twin.project_mm("top", twin.cube_position_mm()))
    fresh, stale_called_fresh = 0, 0
    while fresh < 3:
        advance(0.01 if not stale_called_fresh else 0.03)
        stamp = world.exposure_stamp_ns("top")
        old_rule = wall[0] - int(twin.camera_latency_s("top") * 1e9)  # "now minus the latency"
        if old_rule <= changed_ns:
            continue  # both call this frame old
        frame = twin.render("top")
        detection = detector.detect(frame)
        shows_new = detection.found and detection.candidates == 1 and np.linalg.norm(detection.centroid_px - new) < 3
        stale_called_fresh += not shows_new
        if stamp > changed_ns:
            assert shows_new, (detection.reason, detection.centroid_px, new)
            fresh += 1
    assert stale_called_fresh > 0  # the old stamps called frames fresh that still showed the cube where it was
    twin.close()
