"""The workspace, move box and keep-out volumes as the running driver enforces them.

The driver is asked for its parameters: a driver with issue 13's safety geometry names its ``safety_file`` (the
boxes then come from ``uarm.safety``, laid over ``config/ros/safety.yaml``); an older driver declares the boxes
themselves (``workspace_min/max``, ``move_min/max``)."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

DRIVER_NODES = ("uarm_driver", "twin")  # the node that serves the arm (robot driver, or the twin)
_NAMES = ["safety_file", "workspace_min", "workspace_max", "move_min", "move_max"]


@dataclass
class DriverGeometry:
    driver: str
    workspace_low: np.ndarray
    workspace_high: np.ndarray
    move_low: np.ndarray
    move_high: np.ndarray
    floor_z: float
    keep_out: list[tuple[str, np.ndarray, np.ndarray]] = field(default_factory=list)
    source: str = ""

    def refusal(self, target_m: np.ndarray) -> str | None:
        """Why the driver would refuse a tool target (outside the workspace, below the floor, in a keep-out)."""
        target_m = np.asarray(target_m, float)
        lo, hi = self.workspace_low, self.workspace_high
        outside = [a for i, a in enumerate("xyz") if not lo[i] - 1e-9 <= target_m[i] <= hi[i] + 1e-9]
        if outside:
            return (f"outside the workspace {np.round(lo * 1000, 1).tolist()}..{np.round(hi * 1000, 1).tolist()} mm "
                    f"(axis {', '.join(outside)})")
        if target_m[2] < self.floor_z - 1e-9:
            return f"below the floor z {self.floor_z * 1000:.1f} mm"
        for name, low, high in self.keep_out:
            if np.all(target_m >= low) and np.all(target_m <= high):
                return f"inside the keep-out volume {name!r}"
        return None


def _from_safety(driver: str, safety_file: str) -> DriverGeometry:
    from uarm.safety import load_safety_geometry

    g = load_safety_geometry(safety_file or None)
    ws, mv = g.workspace_box(), g.move_box()
    return DriverGeometry(driver, np.array(ws.low), np.array(ws.high), np.array(mv.low), np.array(mv.high),
                          float(g.floor_z_m()), [(n, np.array(b.low), np.array(b.high)) for n, b in g.keep_out_boxes()],
                          g.source)


def _keep_out_of_default_geometry() -> list[tuple[str, np.ndarray, np.ndarray]]:
    from uarm.safety import load_safety_geometry

    return [(n, np.array(b.low), np.array(b.high)) for n, b in load_safety_geometry().keep_out_boxes()]


def query_driver_geometry(node, timeout_s: float = 10.0) -> DriverGeometry | None:
    """Ask the running driver (rclpy ``node`` spun by another thread); None if none answers in ``timeout_s``."""
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import GetParameters

    from ros_nodes.service_call import call_or_none

    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:  # discovery of a fresh process takes a moment
        present = {name for name, _ in node.get_node_names_and_namespaces()}
        for name in (n for n in DRIVER_NODES if n in present):
            client = node.create_client(GetParameters, f"/{name}/get_parameters")
            try:
                if not client.wait_for_service(timeout_sec=2.0):
                    continue
                values = {}
                for wanted in _NAMES:  # one by one: a name the driver does not declare fails the whole request
                    response = call_or_none(client, GetParameters.Request(names=[wanted]), 5.0, wait_s=0.0)
                    if response is not None and len(response.values) == 1:
                        values[wanted] = response.values[0]
                if not values:
                    continue
                if "safety_file" in values and values["safety_file"].type == ParameterType.PARAMETER_STRING:
                    return _from_safety(name, values["safety_file"].string_value)
                arrays = {k: np.array(v.double_array_value, float) for k, v in values.items()
                          if v.type == ParameterType.PARAMETER_DOUBLE_ARRAY}
                if len(arrays) == 4:
                    return DriverGeometry(name, arrays["workspace_min"], arrays["workspace_max"], arrays["move_min"],
                                          arrays["move_max"], float(arrays["workspace_min"][2]),
                                          _keep_out_of_default_geometry(), f"/{name} parameters")
            finally:
                node.destroy_client(client)
        time.sleep(0.2)
    return None
