"""``sslrl jog x|y|z MM`` and ``sslrl jog touch-off``: the arm by millimetres from the command line.

A jog is one absolute goal on ``/uarm/goal`` (the driver's move interface): the current pose plus the step,
checked first against the workspace box that the running driver enforces (read from its parameters), so a move
outside it is refused here with the limits named, and refused again by the driver if it gets that far.
Touch-off lowers the tip in small steps until the suction cup's limit switch (the driver's ``tip_switch``
status) fires, takes the measured z as the table height and stores it once, with ``uarm.safety``'s
``write_table_height``, in the site safety file that the safety geometry reads.
"""

from __future__ import annotations

import os
import threading
import time

import numpy as np

from ros_nodes.launcher import stack_environment

AXES = {"x": 0, "y": 1, "z": 2}


class JogError(ValueError):
    """A jog that is refused or cannot be done; the message says why (exit 2)."""


class ArmLink:
    """A short-lived rclpy node: pose, goal results and driver status, goals sent and awaited."""

    def __init__(self, timeout_s: float = 20.0) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import MultiThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from ros_nodes import contract
        from ros_nodes.waiting import Mailbox

        os.environ.update({k: v for k, v in stack_environment().items() if k.startswith(("ROS_", "FASTRTPS"))})
        self.contract = contract
        self.timeout_s = timeout_s
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("sslrl_jog", context=self.context)
        self.mail = Mailbox(JogError)
        self.pose = None
        self.status: dict[str, str] = {}
        self.status_ns = 0
        self.results: dict[str, object] = {}
        n = self.node
        n.create_subscription(contract.POSE.type, contract.POSE.name, self._on_pose, contract.POSE.qos_sub)
        n.create_subscription(contract.COMMAND_RESULT.type, contract.COMMAND_RESULT.name, self._on_result,
                              contract.COMMAND_RESULT.qos_sub)
        n.create_subscription(contract.DRIVER_STATUS.type, contract.DRIVER_STATUS.name, self._on_status,
                              contract.DRIVER_STATUS.qos_sub)
        self.goal_pub = n.create_publisher(contract.GOAL.type, contract.GOAL.name, contract.GOAL.qos_pub)
        self.executor = MultiThreadedExecutor(num_threads=2, context=self.context)
        self.executor.add_node(n)
        self._stop = threading.Event()
        self._spinner = threading.Thread(target=self._spin, name="jog-spin", daemon=True)
        self._spinner.start()

    def _spin(self) -> None:
        # in short slices, so that close() can end the thread before the node goes away (a spin that outlives its
        # node dies with a traceback)
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def _on_pose(self, msg) -> None:
        self.mail.update(lambda: setattr(self, "pose", msg))

    def _on_result(self, msg) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        self.mail.update(lambda: self.results.__setitem__(values.get("command_stamp", ""), (msg, values)))

    def _on_status(self, msg) -> None:
        if msg.status:
            values = {kv.key: kv.value for kv in msg.status[0].values}

            def store():
                self.status = values
                self.status_ns = time.monotonic_ns()
            self.mail.update(store)

    def position_m(self) -> np.ndarray:
        pose = self.mail.wait(lambda: self.pose, self.timeout_s,
                              f"a pose on {self.contract.POSE.name} (is the stack running: sslrl up twin|robot?)")
        return np.array([pose.point.x, pose.point.y, pose.point.z])

    def limits(self):
        """The workspace, floor and keep-out volumes as the running driver enforces them."""
        from sslrl.view.geometry import DRIVER_NODES, query_driver_geometry

        geometry = query_driver_geometry(self.node, self.timeout_s)
        if geometry is None:
            raise JogError(f"no arm driver ({' or '.join(DRIVER_NODES)}) answered with its workspace in "
                           f"{self.timeout_s:g} s: start the stack first (sslrl up twin|robot)")
        return geometry

    def goal(self, target_m: np.ndarray) -> tuple[bool, str, np.ndarray | None]:
        """Send one absolute goal; return (ok, driver's message, reached position in m)."""
        msg = self.contract.GOAL.type()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = self.contract.BASE_FRAME
        msg.point.x, msg.point.y, msg.point.z = (float(v) for v in target_m)
        key = self.contract.stamp_to_str(msg.header.stamp)
        self.mail.wait(lambda: self.goal_pub.get_subscription_count() > 0 or None, self.timeout_s,
                       f"the driver to subscribe to {self.contract.GOAL.name}")
        self.goal_pub.publish(msg)
        result, values = self.mail.wait(lambda: self.results.pop(key, None), self.timeout_s,
                                        f"the driver's result for the goal {key}")
        reached = np.array([float(values[a]) for a in "xyz"]) if "x" in values else None
        return result.level == result.OK, result.message, reached

    def fresh_status(self) -> dict[str, str]:
        """The next status the driver publishes (1 Hz; a loaded host can delay one by seconds)."""
        since = time.monotonic_ns()
        return self.mail.wait(lambda: self.status if self.status_ns > since else None, self.timeout_s,
                              f"a driver status on {self.contract.DRIVER_STATUS.name}")

    def close(self) -> None:
        import rclpy

        self._stop.set()
        self._spinner.join(timeout=5.0)
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _mm(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{c * 1000:.1f}" for c in v) + "] mm"


def jog(link: ArmLink, axis: str, millimetres: float) -> np.ndarray:
    """Step the tool ``millimetres`` along ``axis``; returns the reached position (m). Refuses (JogError)
    targets outside the driver's workspace without sending anything."""
    if axis not in AXES:
        raise JogError(f"axis must be x, y or z, got {axis!r}")
    if not np.isfinite(millimetres) or abs(millimetres) > 100.0:
        raise JogError(f"a jog is at most 100 mm, got {millimetres}")
    start = link.position_m()
    target = start.copy()
    target[AXES[axis]] += millimetres / 1000.0
    geometry = link.limits()
    why = geometry.refusal(target)
    if why is not None:
        raise JogError(f"refused: target {np.round(target * 1000, 1).tolist()} mm is {why} of /{geometry.driver}; "
                       "nothing was sent")
    ok, message, reached = link.goal(target)
    if not ok:
        raise JogError(f"the driver refused the jog to {_mm(target)}: {message}")
    return reached if reached is not None else link.position_m()


def find_table(link: ArmLink, step_mm: float = 1.0, max_travel_mm: float = 60.0,
               retract_mm: float = 10.0) -> float:
    """Lower the tip from where it is in ``step_mm`` steps until the suction-cup switch reports pressed; return
    the measured tip z (m) at that moment, after retracting ``retract_mm``."""
    if not 0.1 <= step_mm <= 5.0:
        raise JogError(f"--step-mm must be in [0.1, 5] mm, got {step_mm}")
    status = link.fresh_status()
    if "tip_switch" not in status:
        raise JogError("the driver reports no suction-cup switch (status has no tip_switch): touch-off needs the "
                       "real driver (`sslrl up robot`, or `sslrl up twin-serial` against the emulated firmware)")
    if status["tip_switch"] == "pressed":
        raise JogError("the suction-cup switch is already pressed: jog up (sslrl jog z 10) and try again")
    limits = link.limits()
    position = link.position_m()
    floor = max(limits.workspace_low[2], limits.floor_z, position[2] - max_travel_mm / 1000.0)
    z = position[2]
    while True:
        z = z - step_mm / 1000.0
        if z < floor - 1e-9:
            raise JogError(f"the switch did not fire down to z {floor * 1000:.1f} mm (the floor of /{limits.driver}'s "
                           f"geometry, {limits.source}, or {max_travel_mm:g} mm of travel): is the table lower than "
                           "the safety geometry allows (lower table_z_m in the site file first), or the switch "
                           "unplugged?")
        ok, message, reached = link.goal(np.array([position[0], position[1], z]))
        if not ok:
            raise JogError(f"the driver refused the touch-off step to z {z * 1000:.1f} mm: {message}")
        if link.fresh_status().get("tip_switch") == "pressed":
            table = float(link.position_m()[2] if reached is None else reached[2])
            break
    up = np.array([position[0], position[1], min(table + retract_mm / 1000.0, limits.workspace_high[2])])
    link.goal(up)
    return table


def store_table_height(table_z_m: float, path: str | None = None):
    """Write the table height into the site safety file (``uarm.safety``); returns (path, geometry)."""
    try:
        from uarm import safety
    except ImportError as exc:
        raise JogError(f"measured table z {table_z_m * 1000:.2f} mm, NOT stored: this tree has no uarm.safety "
                       "(the safety geometry of issue 13)") from exc
    target = path or safety.site_path()
    return target, safety.write_table_height(target, table_z_m)
