"""``sslrl up robot --dry-run``: cameras, calibration, target and learner live, the arm read-only.

The stack's driver node is replaced by :class:`DryRunDriverNode`: the real driver (serial client, topics, pose,
status) over a backend that refuses every move and pump-on before anything reaches the arm, and a no-op reset
service in place of the reset node (a reset moves the arm). The learner runs unchanged: its moves go out on
``/uarm/move``, the view draws them as the action, and the driver answers each with ``refused: dry run``."""

from __future__ import annotations

import sys

import numpy as np

from ros_nodes import contract
from ros_nodes.arm_node import ArmNode
from ros_nodes.node_main import run_node
from uarm.backend import ArmBackend, ArmError, ArmRefused

DRIVER_MODULES = {"ros_nodes.driver_node": "sslrl.bringup.dry_run"}
RESET_MODULE = "ros_nodes.reset_node"
REFUSAL = "dry run: the arm is read-only"


class ReadOnlyBackend:
    """Any ``ArmBackend`` with motion and pump-on refused; reading (pose, pump, health), stop and pump-off pass."""

    def __init__(self, inner: ArmBackend) -> None:
        self.inner = inner
        self.refused = 0

    def move_to(self, xyz_mm: np.ndarray, speed_mm_per_s: float) -> np.ndarray:
        self.refused += 1
        raise ArmRefused(f"{REFUSAL} (move to {np.round(np.asarray(xyz_mm, float), 1).tolist()} mm not sent)")

    def set_pump(self, on: bool) -> None:
        if on:  # ArmError: the driver answers the pump service with success false and this message
            self.refused += 1
            raise ArmError(f"{REFUSAL} (pump on not sent)")
        self.inner.set_pump(False)

    def health(self) -> dict[str, str]:
        return {**self.inner.health(), "dry_run": "true", "dry_run_refused": str(self.refused)}

    def __getattr__(self, name: str):
        return getattr(self.inner, name)


def dry_run_specs(specs: list) -> list:
    """The stack with its driver read-only and without the reset node; refuses stacks whose arm it cannot wrap."""
    drivers = [s for s in specs if s.module in DRIVER_MODULES]
    if not drivers:
        raise ValueError("--dry-run needs a stack with a separate arm driver node (robot, twin-serial); in the "
                         f"stack {[s.name for s in specs]} the arm is part of another node")
    out = []
    for spec in specs:
        if spec.module == RESET_MODULE:
            continue
        if spec.module in DRIVER_MODULES:
            spec = type(spec)(spec.name, DRIVER_MODULES[spec.module], spec.main, dict(spec.parameters))
        out.append(spec)
    return out


class DryRunDriverNode(ArmNode):
    """The uArm driver with the arm read-only, and ``/reset`` answered without moving."""

    def __init__(self, **kwargs) -> None:
        from ros_nodes.driver_node import _serial_backend

        try:
            super().__init__(lambda node: ReadOnlyBackend(_serial_backend(node)), node_name="uarm_driver", **kwargs)
        except ArmError as exc:
            raise ValueError(f"uarm_driver: cannot start: {exc}") from exc
        self.create_service(contract.RESET.type, contract.RESET.name, self._on_reset)
        self.get_logger().warning("DRY RUN: the arm is read-only; moves and pump-on are refused, /reset moves nothing")

    def _on_reset(self, request, response):
        response.success, response.message = True, f"{REFUSAL}: reset skipped, the arm stays where it is"
        return response


def main(args: list[str] | None = None) -> None:
    sys.exit(run_node(DryRunDriverNode, args))


if __name__ == "__main__":
    main()
