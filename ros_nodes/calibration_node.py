"""Calibration service: drive the arm through the pose grid, detect the tag in each camera, fit and save the
maps, publish them latched. At start, maps saved earlier are loaded and published."""

from __future__ import annotations

import sys
from pathlib import Path

from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from calibration import overlays
from calibration.errors import CalibrationError, CalibrationFileError
from calibration.routine import PoseGrid, QualityThresholds, collect_tag_samples, fit_camera_calibration
from calibration.storage import load_calibration, save_calibration
from calibration.tags import TagDetector
from ros_nodes import contract, params
from ros_nodes.arm_client import ArmStopped, RosArm
from ros_nodes.calibration_msgs import to_camera_info
from ros_nodes.camera_client import RosCamera
from ros_nodes.images import to_msg
from ros_nodes.node_main import run_node


class _DebugTap:
    """Between the routine and its cameras and detector: every tag detection is drawn and published on
    CALIBRATION_DEBUG, labelled with the camera whose frame it came from."""

    def __init__(self, node: Node, detector: TagDetector) -> None:
        self.node = node
        self.detector = detector
        self.camera = ""
        self.pub = node.create_publisher(contract.CALIBRATION_DEBUG.type, contract.CALIBRATION_DEBUG.name,
                                         contract.CALIBRATION_DEBUG.qos_pub)

    def source(self, camera: str, source):
        tap = self

        class _Source:
            def grab(self):
                tap.camera = camera
                return source.grab()

        return _Source()

    def detect_id(self, frame, tag_id: int):
        tag = self.detector.detect_id(frame, tag_id)
        image = overlays.draw_tag(frame, tag, self.camera)
        self.pub.publish(to_msg(image, self.node.get_clock().now().to_msg(), self.camera))
        return tag


class CalibrationNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("calibration", **kwargs)

        def declare(name, default, description):
            return params.declare(self, name, default, description)  # ints accepted for floats

        self.cameras = list(declare("cameras", ["top"], "cameras to calibrate"))
        self.directory = Path(declare("directory", "config/calibration", "where <prefix>_<camera>.yaml live"))
        self.prefix = declare("prefix", "robot", "file name prefix (twin, robot)")
        self.tag_id = declare("tag_id", 0, "AprilTag tag36h11 id on the end effector")
        self.tag_offset_mm = list(declare("tag_offset_mm", [0.0, 0.0, 90.0], "tag centre minus tool tip, mm"))
        self.heights_mm = list(declare("heights_mm", [30.0, 70.0, 110.0, 150.0], "tool heights of the grid"))
        self.grid = list(declare("grid", [5, 5], "stretch x angle poses per height"))
        self.tag_upsample = declare("tag_upsample", 2, "enlarge frames before tag detection")
        unknown = [c for c in self.cameras if c not in contract.CAMERAS]
        if unknown or len(self.grid) != 2 or len(self.tag_offset_mm) != 3:
            raise ValueError(f"calibration: cameras must be among {contract.CAMERAS} (got {unknown}), grid two "
                             "integers, tag_offset_mm three numbers")
        group = ReentrantCallbackGroup()
        self.debug = _DebugTap(self, TagDetector(upsample=self.tag_upsample))
        self.arm = RosArm(self)
        self.sources = {c: RosCamera(self, c) for c in self.cameras}
        topics = {c: contract.calibration(c) for c in self.cameras}
        self.pubs = {c: self.create_publisher(t.type, t.name, t.qos_pub) for c, t in topics.items()}
        self.create_service(contract.CALIBRATE.type, contract.CALIBRATE.name, self._on_run, callback_group=group)
        for camera in self.cameras:
            self._publish_saved(camera)

    def _path(self, camera: str) -> Path:
        return self.directory / f"{self.prefix}_{camera}.yaml"

    def _publish_saved(self, camera: str) -> None:
        path = self._path(camera)
        if not path.exists():
            self.get_logger().warning(f"no calibration for {camera} at {path}: call {contract.CALIBRATE.name}")
            return
        try:
            calibration = load_calibration(path, camera=camera)
        except CalibrationFileError as exc:
            self.get_logger().error(f"ignoring {path}: {exc}")
            return
        self.pubs[camera].publish(to_camera_info(calibration, self.get_clock().now().to_msg()))
        self.get_logger().info(f"published saved calibration of {camera} from {path}")

    def _on_run(self, request, response):
        try:
            response.message = self.run()
            response.success = True
        except ArmStopped as exc:  # the stop latch engaged mid-routine: abort, nothing is saved
            response.success, response.message = False, f"calibration aborted: {exc}"
            self.get_logger().error(response.message)
        except (CalibrationError, TimeoutError, RuntimeError, ValueError) as exc:
            response.success, response.message = False, str(exc)
            self.get_logger().error(f"calibration failed: {exc}")
        return response

    def run(self) -> str:
        self.arm.wait_until_ready()
        self.arm.check_not_latched()
        grid = PoseGrid(heights_mm=tuple(self.heights_mm), n_stretch=int(self.grid[0]), n_angle=int(self.grid[1]))
        sources = {c: self.debug.source(c, s) for c, s in self.sources.items()}
        collection = collect_tag_samples(self.arm, sources, grid.poses(0), self.tag_id, self.tag_offset_mm,
                                         detector=self.debug)
        lines = []
        for camera in self.cameras:
            calibration = fit_camera_calibration(collection.cameras[camera], self.tag_id, self.tag_offset_mm,
                                                 QualityThresholds(), source=f"ros {self.get_name()}")
            self.directory.mkdir(parents=True, exist_ok=True)
            save_calibration(calibration, self._path(camera))
            self.pubs[camera].publish(to_camera_info(calibration, self.get_clock().now().to_msg()))
            q = calibration.quality
            lines.append(f"{camera}: {q.points_used} points, held-out mean {q.heldout_mm.mean:.2f} mm, "
                         f"max {q.heldout_mm.max:.2f} mm")
        return "; ".join(lines)


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(CalibrationNode, args, threads=3))


if __name__ == "__main__":
    main()
