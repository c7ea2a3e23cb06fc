"""What the arm node needs from an arm: the uArm over serial on the robot, the MuJoCo twin in simulation.

Plain Python (no rclpy). Millimetres and the firmware's robot frame live here; the node converts to metres.
All calls may block (serial I/O, simulated motion) and are made from the node's one arm worker thread,
except ``stop()``, which may be called from any thread while a move is in progress.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

# Pump states as the firmware reports them (P2231 / the 4.x status query).
PUMP_OFF = 0
PUMP_ON_EMPTY = 1  # firmware "working, nothing held"
PUMP_HOLDING = 2  # firmware "grabbing" (pump current drops when the cup is sealed)


class ArmError(RuntimeError):
    """The arm could not do what was asked (lost connection, timeout, firmware error); the message says why."""


class MoveInterrupted(ArmError):
    """``stop()`` was called while the move ran (watchdog, STOP service); ``position_mm`` is where it stopped."""

    def __init__(self, message: str, position_mm: np.ndarray | None = None) -> None:
        super().__init__(message)
        self.position_mm = position_mm


class ArmRefused(ValueError):
    """A command refused before anything moved (unreachable, outside the workspace, NaN)."""


class ArmBackend(Protocol):
    def connect(self) -> None:
        """Open the device (or model) and bring the arm to a known state; raise ArmError if impossible."""

    def close(self) -> None:
        """Pump off, arm stopped, device released. Safe to call twice."""

    def is_reachable(self, xyz_mm: np.ndarray) -> bool:
        """The arm's own reachability rules (checked before anything is sent)."""

    def move_to(self, xyz_mm: np.ndarray, speed_mm_per_s: float) -> np.ndarray:
        """Move the tool tip and return when the arm has stopped; return the measured position (mm).
        Raise ArmRefused for an unreachable target and ArmError when the move failed."""

    def position_mm(self) -> np.ndarray:
        """Measured tool-tip position (3,), mm, robot frame."""

    def set_pump(self, on: bool) -> None: ...

    def pump_status(self) -> int:
        """0 off, 1 on and nothing held, 2 holding (firmware P2231)."""

    def stop(self) -> None:
        """Stop any motion now and drop queued moves (thread-safe)."""

    def health(self) -> dict[str, str]:
        """Key/value diagnostics: dialect, connected, counts of faults seen, last error."""
