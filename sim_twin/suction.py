"""The suction cup: pump, grip (a weld switched on while the pump runs and the cup touches the cube) and the
tip limit switch, with the firmware's status codes."""

from __future__ import annotations

import mujoco
import numpy as np

from uarm.backend import PUMP_HOLDING, PUMP_OFF, PUMP_ON_EMPTY  # noqa: F401  (the firmware's codes)

# MuJoCo reports a contact once the geoms touch (distance <= 0); the seal tolerates a hair of air gap.
_SEAL_DISTANCE_M = 0.0005
_SWITCH_DISTANCE_M = 0.0


class SuctionCup:
    """Owns the `suction_weld` equality of a twin model and decides when the cube is held."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self._model = model
        self._data = data
        self._cup_geom = model.geom("suction_cup").id
        self._cube_geom = model.geom("cube_geom").id
        self._effector_body = model.body("end_effector").id
        self._cube_body = model.body("cube").id
        self._weld = model.equality("suction_weld").id
        self.pump_on = False

    @property
    def holding(self) -> bool:
        return bool(self._data.eq_active[self._weld])

    def status(self) -> int:
        if not self.pump_on:
            return PUMP_OFF
        return PUMP_HOLDING if self.holding else PUMP_ON_EMPTY

    def _cup_contact_distances(self) -> list[tuple[int, float]]:
        """(other geom, signed distance in m) of every contact the cup has now."""
        found = []
        for contact in self._data.contact[: self._data.ncon]:
            pair = (int(contact.geom1), int(contact.geom2))
            if self._cup_geom in pair:
                other = pair[1] if pair[0] == self._cup_geom else pair[0]
                found.append((other, float(contact.dist)))
        return found

    def touching_cube(self) -> bool:
        return any(
            geom == self._cube_geom and dist <= _SEAL_DISTANCE_M
            for geom, dist in self._cup_contact_distances()
        )

    def tip_switch(self) -> bool:
        """Pressed while the cup is pushed against anything (table, cube) or holds the cube."""
        if self.holding:
            return True
        return any(dist <= _SWITCH_DISTANCE_M for _, dist in self._cup_contact_distances())

    def update(self) -> None:
        """Grip when the pump runs and the cup seals on the cube; let go when the pump stops."""
        if self.pump_on and not self.holding and self.touching_cube():
            self._attach()
        elif not self.pump_on and self.holding:
            self._data.eq_active[self._weld] = 0

    def release(self) -> None:
        self.pump_on = False
        self._data.eq_active[self._weld] = 0

    def _attach(self) -> None:
        # Weld at the current relative pose, so the cube does not jump when the grip starts.
        d = self._data
        p1, p2 = d.xpos[self._effector_body], d.xpos[self._cube_body]
        q1, q2 = d.xquat[self._effector_body], d.xquat[self._cube_body]
        rel_pos = d.xmat[self._effector_body].reshape(3, 3).T @ (p2 - p1)
        q1_inv = np.empty(4)
        mujoco.mju_negQuat(q1_inv, q1)
        rel_quat = np.empty(4)
        mujoco.mju_mulQuat(rel_quat, q1_inv, q2)
        eq_data = self._model.eq_data[self._weld]
        eq_data[0:3] = 0.0  # anchor at the cube's origin
        eq_data[3:6] = rel_pos
        eq_data[6:10] = rel_quat
        d.eq_active[self._weld] = 1
