"""The twin's cameras plus its serial emulator on a pseudo-terminal, for running the real uArm driver node
against the twin (``sslrl up twin-serial``). The emulator steps the physics; this node only renders."""

from __future__ import annotations

import sys
from dataclasses import dataclass

from rclpy.node import Node

from ros_nodes.node_main import run_node
from ros_nodes.params import declare_settings
from ros_nodes.twin_node import TwinCameras, TwinWorld, build_twin
from sim_twin.serial_emulator import UArmSerialEmulator
from sslrl_core.settings import setting
from uarm.safety import load_safety_geometry


@dataclass(frozen=True)
class TwinSerialConfig:
    """The serial twin's own parameters (its cameras' and realism's are ``twin_node``'s)."""

    dialect: str = setting("4.x", help="firmware dialect the emulator speaks", choices=("3.x", "4.x"), flag=None)
    serial_link: str = setting("/tmp/sslrl-uarm", help="stable path of the emulated port (the driver's port)",
                               flag=None)
    safety_file: str | None = setting(None, help="safety geometry file over config/ros/safety.yaml: the table "
                                      "height", unset="the site file", flag=None)


class TwinSerialNode(Node):
    def __init__(self, **kwargs) -> None:
        super().__init__("twin", **kwargs)
        p, _ = declare_settings(self, TwinSerialConfig)  # a bad value: a one-line ValueError naming it
        dialect, link, safety_file = p["dialect"], p["serial_link"], p["safety_file"]
        geometry = load_safety_geometry(safety_file)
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
