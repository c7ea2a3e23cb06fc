"""The 3-D scene of the view in ``uarm_base``: the arm's tip, the cube, the learner's last action, the move box,
the workspace and the keep-out volumes, as one ``foxglove.SceneUpdate``."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from foxglove.messages import (
    Color,
    CubePrimitive,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

BASE_FRAME = "uarm_base"
TIP_DIAMETER_M = 0.012
ACTION_ARROW_M = 0.05  # a full-scale action (|a| = 1 on an axis) is drawn this long


@dataclass
class Box:
    name: str
    low: np.ndarray
    high: np.ndarray


@dataclass
class SceneState:
    """What the scene shows; None fields are left out."""

    tip_m: np.ndarray | None = None
    cube_m: np.ndarray | None = None
    cube_size_m: float = 0.025
    action: tuple[float, float, float] | None = None
    move_box: Box | None = None
    workspace: Box | None = None
    keep_out: list[Box] = field(default_factory=list)
    stopped: bool = False
    no_target: str | None = None
    """The target node's refusal ("no target: two cube-sized red blobs ..."), None while it finds the cube."""


NO_TARGET_AT_M = (0.22, 0.0, 0.06)  # where the refusal is written when no cube was ever seen (over the desk)


def _pose(xyz) -> Pose:
    x, y, z = (float(v) for v in xyz)
    return Pose(position=Vector3(x=x, y=y, z=z), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0))


def _box_edges(box: Box) -> list[Point3]:
    """The 12 edges of an axis-aligned box as LineList point pairs."""
    lo, hi = np.asarray(box.low, float), np.asarray(box.high, float)
    corners = [np.array([(hi if i & 1 else lo)[0], (hi if i & 2 else lo)[1], (hi if i & 4 else lo)[2]])
               for i in range(8)]
    points = []
    for a in range(8):
        for bit in (1, 2, 4):
            b = a | bit
            if b != a:
                points += [Point3(x=float(corners[a][0]), y=float(corners[a][1]), z=float(corners[a][2])),
                           Point3(x=float(corners[b][0]), y=float(corners[b][1]), z=float(corners[b][2]))]
    return points


def _entity(entity_id: str, stamp: Timestamp, **primitives) -> SceneEntity:
    return SceneEntity(timestamp=stamp, frame_id=BASE_FRAME, id=entity_id, frame_locked=True, **primitives)


def scene_update(state: SceneState, stamp_ns: int) -> SceneUpdate:
    stamp = Timestamp(sec=stamp_ns // 1_000_000_000, nsec=stamp_ns % 1_000_000_000)
    entities = []
    if state.tip_m is not None:
        color = Color(r=0.9, g=0.1, b=0.1, a=1.0) if state.stopped else Color(r=0.1, g=0.4, b=0.95, a=1.0)
        size = Vector3(x=TIP_DIAMETER_M, y=TIP_DIAMETER_M, z=TIP_DIAMETER_M)
        label = "tip (STOPPED)" if state.stopped else "tip"
        entities.append(_entity("tip", stamp, spheres=[SpherePrimitive(pose=_pose(state.tip_m), size=size,
                                                                       color=color)],
                                texts=[TextPrimitive(pose=_pose(np.asarray(state.tip_m) + [0, 0, 0.02]),
                                                     billboard=True, font_size=12.0, scale_invariant=True,
                                                     color=Color(r=1, g=1, b=1, a=1), text=label)]))
        if state.action is not None:
            end = np.asarray(state.tip_m, float) + np.asarray(state.action, float) * ACTION_ARROW_M
            entities.append(_entity("action", stamp, lines=[LinePrimitive(
                type=LinePrimitiveLineType.LineStrip, pose=_pose((0, 0, 0)), thickness=3.0, scale_invariant=True,
                points=[Point3(x=float(a), y=float(b), z=float(c)) for a, b, c in (state.tip_m, end)],
                color=Color(r=1.0, g=0.8, b=0.0, a=1.0))]))
    if state.cube_m is not None:
        s = state.cube_size_m
        # A refused target keeps its last position, drawn as a faint ghost: the learner is not rewarded from it.
        color = Color(r=0.9, g=0.15, b=0.15, a=0.9) if state.no_target is None else Color(r=0.6, g=0.6, b=0.6, a=0.3)
        entities.append(_entity("cube", stamp, cubes=[CubePrimitive(
            pose=_pose(state.cube_m), size=Vector3(x=s, y=s, z=s), color=color)]))
    if state.no_target is not None:
        where = np.asarray(state.cube_m if state.cube_m is not None else NO_TARGET_AT_M, float) + [0, 0, 0.03]
        entities.append(_entity("no_target", stamp, texts=[TextPrimitive(
            pose=_pose(where), billboard=True, font_size=13.0, scale_invariant=True,
            color=Color(r=1.0, g=0.35, b=0.2, a=1.0), text=state.no_target)]))
    boxes = [(state.workspace, Color(r=0.6, g=0.6, b=0.6, a=0.6)), (state.move_box, Color(r=0.2, g=0.9, b=0.3, a=1))]
    for box, color in boxes:
        if box is not None:
            entities.append(_entity(box.name, stamp, lines=[LinePrimitive(
                type=LinePrimitiveLineType.LineList, pose=_pose((0, 0, 0)), thickness=1.5, scale_invariant=True,
                points=_box_edges(box), color=color)]))
    for i, box in enumerate(state.keep_out):
        centre = (np.asarray(box.low, float) + np.asarray(box.high, float)) / 2
        size = np.asarray(box.high, float) - np.asarray(box.low, float)
        entities.append(_entity(f"keep_out/{i}", stamp, cubes=[CubePrimitive(
            pose=_pose(centre), size=Vector3(x=float(size[0]), y=float(size[1]), z=float(size[2])),
            color=Color(r=1.0, g=0.3, b=0.0, a=0.25))],
            texts=[TextPrimitive(pose=_pose(centre), billboard=True, font_size=11.0, scale_invariant=True,
                                 color=Color(r=1, g=0.5, b=0.2, a=1), text=box.name)]))
    return SceneUpdate(entities=entities)
