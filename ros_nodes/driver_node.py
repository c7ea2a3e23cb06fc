"""The uArm Swift Pro driver: ``ArmNode``'s topics and services over the serial client of ``uarm.serial_client``.

Parameters beyond ArmNode's: port (a stable udev name is best), baudrate, dialect (auto, 3.x, 4.x),
command_timeout_s, move_timeout_s. A port that cannot be opened stops the node at start with the reason.
"""

from __future__ import annotations

import os
import sys
import time

from ros_nodes.arm_node import ArmNode
from ros_nodes.node_main import run_node
from ros_nodes.params import declare_all
from uarm.backend import ArmError
from uarm.serial_client import SerialArmBackend


def _serial_backend(node) -> SerialArmBackend:
    p = declare_all(node, {
        "port": ("/dev/ttyACM0", "serial device of the arm (e.g. /dev/uarm from the udev rules)"),
        "baudrate": (115200, "serial speed"),
        "dialect": ("auto", "firmware family: auto (ask P2203), 3.x or 4.x"),
        "command_timeout_s": (2.0, "reply timeout of one command, s"),
        "move_timeout_s": (15.0, "longest move, s"),
        "wait_for_port_s": (10.0, "how long to wait for the port to appear at start, s"),
    })
    port, baudrate, dialect = p["port"], p["baudrate"], p["dialect"]
    command_timeout_s, move_timeout_s, wait_for_port_s = p["command_timeout_s"], p["move_timeout_s"], \
        p["wait_for_port_s"]
    deadline = time.monotonic() + wait_for_port_s
    while not os.path.exists(port) and time.monotonic() < deadline:
        time.sleep(0.1)  # udev (or the twin's emulator) may create the device a moment after we start
    if not os.path.exists(port):
        raise ValueError(f"uarm_driver: serial port {port} does not exist after {wait_for_port_s} s: is the arm "
                         "plugged in and powered, and is `port` right (see `sslrl doctor --udev-rules`)?")
    if dialect not in ("auto", "3.x", "4.x"):
        raise ValueError(f"uarm_driver: dialect must be auto, 3.x or 4.x, got {dialect!r}")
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
