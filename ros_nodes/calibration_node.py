"""Calibration service: drive the arm through the pose grid, detect the tag in each camera, fit and save the
maps, publish them latched. At start, maps saved earlier are loaded and published.

The quality gates are parameters (``quality.<name>``, defaults from ``calibration.routine.QualityThresholds``,
its mm gates in metres: ``quality.max_heldout_mean_m``), and every length is in metres (``heights_m``);
a camera with intrinsics (``<prefix>_<camera>_intrinsics.yaml`` from ``sslrl calibrate intrinsics``) is
fitted with its lens model. After each move the node waits ``settle_s`` and takes the first frame stamped
after that (the camera node subtracts its latency from the stamps), so no frame shows the arm moving.

After the top camera's fit, the on-table check (``on_table_spots``, 0: off): the arm places the cube at spots of
the reset's accepted box (``uarm.cube_placer.ArmCubePlacer``), the new map locates it at the cube's height, and
``quality.max_on_table_*`` and the height error gate the difference from the arm's belief. A refused check, or
a cube that cannot be found or picked, refuses the calibration and saves nothing: the reward depends on it."""

from __future__ import annotations

import dataclasses
import math
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node

from calibration import overlays
from calibration.errors import CalibrationError, CalibrationFileError
from calibration.intrinsics import intrinsics_path, load_intrinsics
from calibration.routine import (
    PoseGrid,
    QualityThresholds,
    TopUp,
    collect_tag_samples,
    fit_camera_calibration,
    gate_on_table,
    measure_on_table_points,
    on_table_height_error_mm,
    on_table_height_warning,
)
from calibration.storage import load_calibration, save_calibration
from calibration.tags import TagDetector
from calibration.target import TargetDetector, TargetLocator
from ros_nodes import contract, params
from ros_nodes.arm_client import ArmStopped, RosArm, declare_settle
from ros_nodes.calibration_msgs import to_camera_info
from ros_nodes.camera_client import RosCamera
from ros_nodes.images import to_msg
from ros_nodes.node_main import run_node
from ros_nodes.params import declare_settings
from ros_nodes.target_node import CubeDetectorSettings
from sslrl_core.settings import setting
from uarm.cube_placer import ArmCubePlacer, CubePlacementError, on_table_spots
from uarm.kinematics import UnreachableError
from uarm.safety import load_safety_geometry

ON_TABLE_CAMERA = "top"  # the camera that finds the cube (the target node's)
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


def _declare_quality(node: Node) -> QualityThresholds:
    """The quality gates as ``quality.<name>`` parameters; the mm gates of ``QualityThresholds`` as metres
    (``max_heldout_mean_mm`` -> ``quality.max_heldout_mean_m``), checked before they are converted. (Declared
    from ``QualityThresholds``' fields, not as settings: a dataclass field cannot be named ``quality.x``.)"""

    def declare(name, default, description):
        return params.declare(node, name, default, description)  # ints accepted for floats

    defaults = QualityThresholds()
    gates = {}
    for f in dataclasses.fields(QualityThresholds):
        default = getattr(defaults, f.name)
        if not f.name.endswith("_mm"):
            gates[f.name] = declare(f"quality.{f.name}", default, f"quality gate {f.name}")
            continue
        name = f"quality.{f.name[:-3]}_m"
        metres = declare(name, default / 1000.0, f"quality gate {f.name[:-3]}, m")
        if not (math.isfinite(metres) and metres > 0):
            raise ValueError(f"calibration: parameter {name} must be a finite number > 0 (m), got {metres!r}")
        gates[f.name] = params.mm(metres)
    return QualityThresholds.from_dict(gates)


@dataclass(frozen=True)
class CalibrationNodeConfig:
    """The calibration node's parameters, with units and bounds (``declare_settings`` makes and checks them);
    the ``quality.*`` gates are declared from ``QualityThresholds`` by ``_declare_quality``."""

    cameras: list[str] = setting(default_factory=lambda: ["top"], help="cameras to calibrate",
                                 choices=contract.CAMERAS, flag=None)
    directory: str = setting("config/calibration", help="where <prefix>_<camera>.yaml live", flag=None)
    prefix: str = setting("robot", help="file name prefix (twin, robot)", flag=None)
    tag_id: int = setting(0, help="AprilTag tag36h11 id on the end effector", low=0, flag=None)
    tag_offset_m: list[float] = setting(default_factory=lambda: [0.0, 0.0, 0.09], length=3, unit="m",
                                        help="tag centre minus tool tip (x, y, z)", flag=None)
    heights_m: list[float] = setting(default_factory=lambda: [0.03, 0.07, 0.11, 0.15], unit="m", low=0,
                                     low_open=True, help="tool heights of the grid", flag=None)
    grid: list[int] = setting(default_factory=lambda: [5, 5], length=2, low=1, unit="poses",
                              help="stretch x angle poses per height", flag=None)
    tag_upsample: int = setting(2, help="enlarge frames before tag detection", unit="x", low=1, flag=None)
    top_up_poses: int = setting(48, help="at most this many extra poses, near where it saw the tag, for a camera "
                                "with fewer points than quality.min_points (0: none)", unit="poses", low=0, flag=None)
    intrinsics_prefix: str | None = setting(None, help="prefix of <prefix>_<camera>_intrinsics.yaml",
                                            unset="the same as prefix", flag=None)
    on_table_spots: int = setting(6, help="cube spots of the on-table check of the top camera, after its fit (0: no "
                                  "check, the saved map has no on-table figure)", unit="spots", low=0, flag=None)
    on_table_seed: int = setting(0, help="seed of the on-table spots (inside the reset's accepted box)", flag=None)
    cube_size_m: float = setting(0.025, help="cube side", unit="m", low=0, low_open=True, flag=None)
    detect_pose_m: list[float] = setting(
        default_factory=lambda: [0.11, -0.19, 0.15], length=3, unit="m", flag=None,
        help="where the arm waits, out of the top camera's view of the cube, while it is located: x, y and z above "
             "the table (as the reset's)")
    safety_file: str | None = setting(None, help="safety geometry file over config/ros/safety.yaml (table height)",
                                      unset="the site file, if any", flag=None)


class CalibrationNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("calibration", **kwargs)

        p, _ = declare_settings(self, CalibrationNodeConfig)  # a bad value: a one-line ValueError naming it
        self.cameras, self.directory, self.prefix = p["cameras"], Path(p["directory"]), p["prefix"]
        self.tag_id, self.grid, self.tag_upsample = p["tag_id"], p["grid"], p["tag_upsample"]
        # Metres here; calibration.routine works in mm (the arm's unit).
        self.tag_offset_mm = params.mm(p["tag_offset_m"])
        self.heights_mm = params.mm(p["heights_m"])
        self.settle = declare_settle(self)
        self.intrinsics_prefix = p["intrinsics_prefix"] or self.prefix
        self.on_table_spots, self.on_table_seed = p["on_table_spots"], p["on_table_seed"]
        self.top_up_poses = p["top_up_poses"]
        self.cube_size_mm = params.mm(p["cube_size_m"])
        self.table_height_mm = load_safety_geometry(p["safety_file"]).table_z_m * 1000.0
        self.detect_pose_mm = np.array(params.mm(p["detect_pose_m"])) + [0.0, 0.0, self.table_height_mm]
        d, _ = declare_settings(self, CubeDetectorSettings)  # the target node's, so both find the cube alike
        self.cube_detector = CubeDetectorSettings(**d).detector_config("calibration")
        self.thresholds = _declare_quality(self)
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
        except (CalibrationError, CalibrationFileError, TimeoutError, RuntimeError, ValueError) as exc:
            response.success, response.message = False, str(exc)
            self.get_logger().error(f"calibration failed: {exc}")
        return response

    def _intrinsics(self, camera: str, image_size):
        """The camera's intrinsics when saved (checked against the frames' size), else None."""
        path = intrinsics_path(self.directory, self.intrinsics_prefix, camera)
        if not path.exists():
            self.get_logger().info(f"no intrinsics for {camera} at {path}: 3x4 map with a radial estimate")
            return None
        return load_intrinsics(path, camera=camera, image_size=image_size)

    def run(self) -> str:
        self.arm.wait_until_ready()
        self.arm.check_not_latched()
        grid = PoseGrid(heights_mm=tuple(self.heights_mm), n_stretch=int(self.grid[0]), n_angle=int(self.grid[1]))
        sources = {c: self.debug.source(c, s) for c, s in self.sources.items()}
        top_up = TopUp(min_points=self.thresholds.min_points, max_poses=self.top_up_poses)
        collection = collect_tag_samples(self.arm, sources, grid.poses(0), self.tag_id, self.tag_offset_mm,
                                         detector=self.debug, settle=self.settle, top_up=top_up)
        if collection.top_up_poses:
            short = {c: len(s) for c, s in collection.cameras.items()}
            self.get_logger().info(f"{collection.top_up_poses} extra poses near where the tag was seen, for the "
                                   f"cameras short of {self.thresholds.min_points} points: now {short}")
        lines = []
        for camera in self.cameras:
            samples = collection.cameras[camera]
            intrinsics = self._intrinsics(camera, samples.image_size)
            calibration = fit_camera_calibration(samples, self.tag_id, self.tag_offset_mm, self.thresholds,
                                                 lens=None if intrinsics is None else intrinsics.lens,
                                                 source=f"ros {self.get_name()}")
            if intrinsics is not None:
                calibration = dataclasses.replace(calibration, camera_id=intrinsics.camera_id)
            if camera == ON_TABLE_CAMERA and self.on_table_spots > 0:
                calibration = self._check_on_table(calibration)  # refused: CalibrationError, nothing saved
            self.directory.mkdir(parents=True, exist_ok=True)
            save_calibration(calibration, self._path(camera))
            self.pubs[camera].publish(to_camera_info(calibration, self.get_clock().now().to_msg()))
            q = calibration.quality
            on_table = ("" if q.on_table_mm is None else
                        f", on the table ({q.on_table_mm.count} cube spots) mean {q.on_table_mm.mean:.2f} mm, "
                        f"max {q.on_table_mm.max:.2f} mm")
            lines.append(f"{camera}: {q.points_used} points, held-out mean {q.heldout_mm.mean:.2f} mm, "
                         f"max {q.heldout_mm.max:.2f} mm{on_table}")
            self.get_logger().info(f"saved {self._path(camera)}: {lines[-1]}")
            warning = on_table_height_warning(calibration, self.thresholds)
            if warning is not None:
                lines.append(f"warning: {warning}")
                self.get_logger().warning(warning)
        return "; ".join(lines)

    def _check_on_table(self, calibration):
        """The arm places the cube at ``on_table_spots`` spots; the new map locates it at the cube's height;
        ``gate_on_table`` (and the height error) decide. A cube that cannot be found or picked refuses the
        calibration: the reward depends on exactly this figure (``on_table_spots:=0`` skips the check)."""
        camera = calibration.camera
        locator = TargetLocator.for_cube(calibration.model, self.table_height_mm, self.cube_size_mm,
                                         TargetDetector(self.cube_detector))
        source = self.sources[camera]

        def locate_cube():
            location = locator.locate(source.grab())
            return location.point_mm if location.found else None

        placer = ArmCubePlacer(self.arm, locate_cube, self.table_height_mm, self.cube_size_mm, self.detect_pose_mm,
                               settle=self.settle)
        spots = on_table_spots(self.on_table_spots, self.on_table_seed)
        self.get_logger().info(f"{camera}: on-table check at {len(spots)} cube spots")
        try:
            believed, located = measure_on_table_points(placer, source, locator, spots)
        except (CubePlacementError, UnreachableError) as exc:
            raise CalibrationError(f"camera {camera!r}: on-table check failed, nothing saved: {exc} "
                                   "(place the cube in the camera's view, or on_table_spots:=0 to skip)") from exc
        errors = np.linalg.norm(located - believed, axis=1)
        errors = np.where(np.isfinite(errors), errors, np.inf)
        height = on_table_height_error_mm(calibration.model, believed, located) if np.isfinite(errors).all() else None
        self.get_logger().info(
            f"{camera}: cube placed at {np.round(believed, 1).tolist()} mm (the arm's belief), located at "
            f"{np.round(located, 1).tolist()} mm: errors {np.round(errors, 2).tolist()} mm"
            + ("" if height is None else f", height error {height:+.1f} mm"))
        return gate_on_table(calibration, errors, self.thresholds, height)


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(CalibrationNode, args, threads=3))


if __name__ == "__main__":
    main()
