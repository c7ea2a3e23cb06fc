"""Colour-threshold cube detection on the top camera, its 3-D position through the calibration, and the
paper's reward from every new pose. Stamped output: targets with their image's stamp, rewards with their
pose's stamp, so a learner can take the first reward computed after the pose it caused.

The colour thresholds and blob limits are parameters (``hsv_hue``, ``hsv_saturation``, ``hsv_value`` in OpenCV
units, hue may wrap: [170, 10]; ``min_area_px``...); ``sslrl target tune`` proposes them from a snapshot.
``/target/mask_image`` shows the thresholded mask while someone subscribes. With a lens model in the
calibration, the cube's centroid is undistorted before it is lifted to 3-D.

What it cannot be sure of is "no target" with the reason, on ``/target/status`` (every frame), in the reward
(``target_found`` false, ``target_reason``) and on the debug image: two cube-sized blobs, a blob at the image
edge, or a blob the arm may be covering (the arm's links, from its kinematics at the reported pose, projected
through the calibration: the estimate is held while they touch the cube, and without one it is no target)."""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PointStamped
from rclpy.node import Node

from calibration import overlays
from calibration.reward import ReachReward
from calibration.target import OPENCV_HUE_MAX, TargetDetector, TargetDetectorConfig, TargetLocator, refused
from calibration.tracking import TargetTracker
from ros_nodes import contract
from ros_nodes.calibration_msgs import model_from_camera_info
from ros_nodes.images import from_msg, to_msg
from ros_nodes.node_main import run_node
from ros_nodes.params import declare_settings
from sslrl_core.settings import setting
from uarm.arm_links import arm_link_points_mm
from uarm.safety import load_safety_geometry

_MM = 1000.0


_DETECTOR = TargetDetectorConfig()


@dataclass(frozen=True)
class TargetNodeConfig:
    """The target node's parameters, with units and bounds (``declare_settings`` makes and checks them); the
    detector's defaults are ``calibration.target.TargetDetectorConfig``'s."""

    camera: str = setting("top", help="camera whose raw images are searched", choices=contract.CAMERAS, flag=None)
    threshold_m: float = setting(0.03, help="success distance between tool tip and cube centre", unit="m", low=0,
                                 low_open=True, high=0.5, high_open=True, flag=None)
    cube_size_m: float = setting(0.025, help="cube side", unit="m", low=0, low_open=True, flag=None)
    occlusion_radius_m: float = setting(0.06, help="hold the estimate while the tool is this close (xy) to it",
                                        unit="m", low=0, flag=None)
    arm_radius_m: float = setting(0.03, help="radius of the tube around the arm's links projected into the image: "
                                  "a cube blob it touches may be covered (0: only occlusion_radius_m)", unit="m",
                                  low=0, flag=None)
    safety_file: str | None = setting(None, help="safety geometry file over config/ros/safety.yaml",
                                      unset="the site file, if any", flag=None)


@dataclass(frozen=True)
class CubeDetectorSettings:
    """The cube's colour thresholds and blob limits, declared once: the target node and the calibration node's
    on-table check take the same parameters (give both the values `sslrl target tune` proposed)."""

    hsv_hue: list[int] = setting(default_factory=lambda: list(_DETECTOR.hsv.hue), length=2, low=0,
                                 high=OPENCV_HUE_MAX - 1, help="hue bounds, OpenCV units, may wrap ([170, 10])",
                                 flag=None)
    hsv_saturation: list[int] = setting(default_factory=lambda: list(_DETECTOR.hsv.saturation), length=2, low=0,
                                        high=255, help="saturation bounds (low, high), OpenCV units", flag=None)
    hsv_value: list[int] = setting(default_factory=lambda: list(_DETECTOR.hsv.value), length=2, low=0, high=255,
                                   help="value bounds (low, high), OpenCV units", flag=None)
    open_kernel_px: int = setting(_DETECTOR.open_kernel_px, help="opening kernel: removes speckle smaller than "
                                  "this (0: off)", unit="px", low=0, flag=None)
    close_kernel_px: int = setting(_DETECTOR.close_kernel_px, help="closing kernel: fills small holes (0: off)",
                                   unit="px", low=0, flag=None)
    min_area_px: int = setting(_DETECTOR.min_area_px, help="smaller blobs are noise", unit="px", low=0, flag=None)
    max_area_px: int = setting(_DETECTOR.max_area_px, help="larger blobs are not the cube", unit="px", low=0,
                               flag=None)
    max_second_blob_ratio: float = setting(_DETECTOR.max_second_blob_ratio, help="a second blob of at least this "
                                           "fraction of the largest's area is another cube candidate: no target",
                                           unit="fraction", low=0, low_open=True, high=1, flag=None)
    edge_margin_px: int = setting(_DETECTOR.edge_margin_px, help="a blob this close to the image border is cut "
                                  "off: no target (0: allowed)", unit="px", low=0, flag=None)

    def detector_config(self, node_name: str) -> TargetDetectorConfig:
        """The detector's config; it checks what one setting cannot (saturation low <= high, min <= max area)."""
        doc = {"hsv": {"hue": self.hsv_hue, "saturation": self.hsv_saturation, "value": self.hsv_value},
               **{name: getattr(self, name) for name in ("open_kernel_px", "close_kernel_px", "min_area_px",
                                                         "max_area_px", "max_second_blob_ratio",
                                                         "edge_margin_px")}}
        try:
            return TargetDetectorConfig.from_dict(doc)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{node_name}: colour threshold parameters: {exc}") from exc


class TargetNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("target", **kwargs)

        p, _ = declare_settings(self, TargetNodeConfig)  # a bad value: a one-line ValueError naming it
        self.camera = p["camera"]
        self.threshold_m, self.cube_size_m = p["threshold_m"], p["cube_size_m"]
        self.occlusion_radius_m, self.arm_radius_m = p["occlusion_radius_m"], p["arm_radius_m"]
        # The table height and the move box drawn on the debug image come from the one safety geometry.
        geometry = load_safety_geometry(p["safety_file"])
        self.table_height_m = geometry.table_z_m
        box = geometry.move_box()
        self.move_min, self.move_max = list(box.low), list(box.high)
        d, _ = declare_settings(self, CubeDetectorSettings)
        self.detector_config = CubeDetectorSettings(**d).detector_config("target")
        self.reward = ReachReward(self.threshold_m * _MM)
        self.tracker: TargetTracker | None = None
        self.calibration_size: tuple[int, int] | None = None
        self.tool_mm: np.ndarray | None = None
        self.box_px: np.ndarray | None = None
        self.last_reward = None
        self.debug_pub = self.create_publisher(contract.TARGET_DEBUG.type, contract.TARGET_DEBUG.name,
                                               contract.TARGET_DEBUG.qos_pub)
        self.mask_pub = self.create_publisher(contract.TARGET_MASK.type, contract.TARGET_MASK.name,
                                              contract.TARGET_MASK.qos_pub)
        self.target_pub = self.create_publisher(contract.TARGET.type, contract.TARGET.name, contract.TARGET.qos_pub)
        self.reward_pub = self.create_publisher(contract.REWARD.type, contract.REWARD.name, contract.REWARD.qos_pub)
        self.status_pub = self.create_publisher(contract.TARGET_STATUS.type, contract.TARGET_STATUS.name,
                                                contract.TARGET_STATUS.qos_pub)
        cal = contract.calibration(self.camera)
        raw = contract.image_raw(self.camera)
        self.create_subscription(cal.type, cal.name, self._on_calibration, cal.qos_sub)
        self.create_subscription(raw.type, raw.name, self._on_image, raw.qos_sub)
        self.create_subscription(contract.POSE.type, contract.POSE.name, self._on_pose, contract.POSE.qos_sub)
        self.create_service(contract.TARGET_FORGET.type, contract.TARGET_FORGET.name, self._on_forget)

    def _on_calibration(self, msg) -> None:
        model = model_from_camera_info(msg)
        locator = TargetLocator.for_cube(model, self.table_height_m * _MM, self.cube_size_m * _MM,
                                         TargetDetector(self.detector_config))
        self.box_px = overlays.project_box(model, np.array(self.move_min) * _MM, np.array(self.move_max) * _MM)
        self.tracker = TargetTracker(locator, self.reward, self.occlusion_radius_m * _MM,
                                     arm_links=arm_link_points_mm if self.arm_radius_m > 0 else None,
                                     arm_radius_mm=self.arm_radius_m * _MM, cube_size_mm=self.cube_size_m * _MM)
        self.calibration_size = (int(msg.width), int(msg.height))
        self.get_logger().info(f"calibration for {self.camera} received ({msg.width}x{msg.height})")

    def _on_forget(self, request, response):
        if self.tracker is not None:
            self.tracker.forget()
        response.success, response.message = True, "target estimate cleared"
        return response

    def _on_image(self, msg) -> None:
        if self.tracker is None:
            return
        if (msg.width, msg.height) != self.calibration_size:
            self.get_logger().error(f"{self.camera} frames are {msg.width}x{msg.height} but the calibration is "
                                    f"{self.calibration_size[0]}x{self.calibration_size[1]}: recalibrate",
                                    throttle_duration_sec=5.0)
            return
        try:
            image = from_msg(msg)
        except ValueError as exc:
            self.get_logger().error(f"bad image on {self.camera}: {exc}", throttle_duration_sec=5.0)
            return
        held_before = self.tracker.state.held
        self.tracker.observe(image, self.tool_mm)
        state = self.tracker.state
        self._publish_status(msg.header.stamp, state, held=state.held > held_before)
        if state.position_mm is not None:
            target = PointStamped()
            target.header.stamp = msg.header.stamp
            target.header.frame_id = contract.BASE_FRAME
            target.point.x, target.point.y, target.point.z = (float(c) / _MM for c in self.tracker.state.position_mm)
            self.target_pub.publish(target)
        if self.mask_pub.get_subscription_count() > 0:
            mask = self.tracker.locator.detector.mask(image)
            self.mask_pub.publish(to_msg(mask[..., None], msg.header.stamp, msg.header.frame_id, encoding="mono8"))
        if self.debug_pub.get_subscription_count() > 0:  # drawing costs nothing when nobody watches
            result = self.last_reward
            detection = self.tracker.locator.detector.detect(image)
            if state.position_mm is None:
                detection = refused(detection, state.reason)  # "no cube: <why>" on the image
            debug = overlays.draw_target(image, detection, self.box_px,
                                         None if result is None else result.distance_mm,
                                         None if result is None else result.reward,
                                         None if result is None else result.success)
            self.debug_pub.publish(to_msg(debug, msg.header.stamp, msg.header.frame_id))

    def _publish_status(self, stamp, state, held: bool) -> None:
        status = DiagnosticStatus(name="target", hardware_id=self.camera)
        if state.position_mm is None:
            status.level, status.message = DiagnosticStatus.ERROR, f"no target: {state.reason}"
        elif held:
            status.level, status.message = DiagnosticStatus.OK, "held: the arm may be covering the cube"
        else:
            status.level, status.message = DiagnosticStatus.OK, "found"
        values = {"found": state.position_mm is not None, "held": held, "stamp": contract.stamp_to_str(stamp)}
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        self.status_pub.publish(status)

    def _on_pose(self, msg) -> None:
        self.tool_mm = np.array([msg.point.x, msg.point.y, msg.point.z]) * _MM
        if self.tracker is None:
            return
        result = self.tracker.reward_for(self.tool_mm)
        self.last_reward = result
        out = DiagnosticArray()
        out.header.stamp = msg.header.stamp  # the pose this reward was computed from
        out.header.frame_id = contract.BASE_FRAME
        level, message = DiagnosticStatus.OK, ""
        if result is None:
            level, message = DiagnosticStatus.WARN, f"no target: {self.tracker.state.reason}"
            values = {"reward": self.reward.failure_reward, "distance_m": float("nan"), "success": False,
                      "target_found": False, "target_reason": self.tracker.state.reason}
        else:
            values = {"reward": result.reward, "distance_m": result.distance_mm / _MM, "success": result.success,
                      "target_found": True}
        out.status = [DiagnosticStatus(level=level, name="reward", message=message,
                                       values=[KeyValue(key=k, value=str(v)) for k, v in values.items()])]
        self.reward_pub.publish(out)


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(TargetNode, args))


if __name__ == "__main__":
    main()
