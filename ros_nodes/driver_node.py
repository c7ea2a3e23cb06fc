"""The uArm Swift Pro driver: ``ArmNode``'s topics and services over the serial client of ``uarm.serial_client``.

Parameters beyond ArmNode's: port (a stable udev name is best), baudrate, dialect (auto, 3.x, 4.x),
command_timeout_s, move_timeout_s. A port that cannot be opened stops the node at start with the reason.
"""

from __future__ import annotations

import os
import sys
import time
from dataclasses import dataclass

from ros_nodes.arm_node import ArmNode
from ros_nodes.node_main import run_node
from ros_nodes.params import declare_settings
from sslrl_core.settings import setting
from uarm.backend import ArmError
from uarm.serial_client import SerialArmBackend


@dataclass(frozen=True)
class SerialDriverConfig:
    """The driver's parameters beyond ``ArmNodeConfig``'s: the serial link."""

    port: str = setting("/dev/ttyACM0", help="serial device of the arm (e.g. /dev/uarm from the udev rules)",
                        flag=None)
    baudrate: int = setting(115200, help="serial speed", unit="baud", low=1, flag=None)
    dialect: str = setting("auto", help="firmware family (auto: ask P2203)", choices=("auto", "3.x", "4.x"),
                           flag=None)
    command_timeout_s: float = setting(2.0, help="reply timeout of one command", unit="s", low=0, low_open=True,
                                       flag=None)
    move_timeout_s: float = setting(15.0, help="longest move", unit="s", low=0, low_open=True, flag=None)
    wait_for_port_s: float = setting(10.0, help="how long to wait for the port to appear at start", unit="s",
                                     low=0, flag=None)


def _serial_backend(node) -> SerialArmBackend:
    p, _ = declare_settings(node, SerialDriverConfig)
    port, baudrate, dialect = p["port"], p["baudrate"], p["dialect"]
    command_timeout_s, move_timeout_s, wait_for_port_s = p["command_timeout_s"], p["move_timeout_s"], \
        p["wait_for_port_s"]
    deadline = time.monotonic() + wait_for_port_s
    while not os.path.exists(port) and time.monotonic() < deadline:
        time.sleep(0.1)  # udev (or the twin's emulator) may create the device a moment after we start
    if not os.path.exists(port):
        raise ValueError(f"uarm_driver: serial port {port} does not exist after {wait_for_port_s} s: is the arm "
                         "plugged in and powered, and is `port` right (see `sslrl doctor --udev-rules`)?")
    return SerialArmBackend(port, baudrate, dialect=None if dialect == "auto" else dialect,
                            command_timeout_s=command_timeout_s, move_timeout_s=move_timeout_s)


class DriverNode(ArmNode):
    def __init__(self, **kwargs) -> None:
        try:
            super().__init__(_serial_backend, node_name="uarm_driver", **kwargs)
        except ArmError as exc:
            raise ValueError(f"uarm_driver: cannot start: {exc}") from exc


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(DriverNode, args, nice=-10))  # the arm's driver is light and safety-critical


if __name__ == "__main__":
    main()
