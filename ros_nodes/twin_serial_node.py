"""The twin's cameras plus its serial emulator on a pseudo-terminal, for running the real uArm driver node
against the twin (``sslrl up twin-serial``). The emulator steps the physics; this node only renders."""

from __future__ import annotations

import sys

from rclpy.node import Node

from ros_nodes.node_main import run_node
from ros_nodes.params import declare
from ros_nodes.twin_node import TwinCameras, TwinWorld, build_twin
from sim_twin.serial_emulator import UArmSerialEmulator
from uarm.safety import load_safety_geometry


class TwinSerialNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("twin", **kwargs)
        dialect = declare(self, "dialect", "4.x", "firmware dialect the emulator speaks (3.x or 4.x)")
        link = declare(self, "serial_link", "/tmp/sslrl-uarm", "stable path of the emulated port (the driver's port)")
        if dialect not in ("3.x", "4.x"):
            raise ValueError(f"twin: dialect must be 3.x or 4.x, got {dialect!r}")
        safety_file = declare(self, "safety_file", "", "safety geometry file over config/ros/safety.yaml "
                              "('' = the site file): the table height")
        geometry = load_safety_geometry(safety_file or None)
        twin = build_twin(self, geometry, firmware=dialect)
        self.world = TwinWorld(twin, step_physics=False)
        self.cameras = TwinCameras(self, self.world, geometry)
        self.emulator = UArmSerialEmulator(twin, dialect=dialect, link=link, twin_lock=self.world.lock).start()
        self.get_logger().info(f"uArm {dialect} emulator on {self.emulator.device_path} (link {link})")
        self.cameras.start()

    def shutdown(self) -> None:
        self.emulator.stop()
        self.cameras.stop()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(TwinSerialNode, args))


if __name__ == "__main__":
    main()
