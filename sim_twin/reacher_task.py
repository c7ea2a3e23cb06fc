"""The uArm reacher task on the twin, split as a dm_control Task is: episode initialisation (all randomness
from the generator it is given), observation and reward. Variants are tagged factories in `TASKS`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from calibration.reward import DEFAULT_THRESHOLD_MM, ReachReward
from sim_twin.arm import UArmTwin
from uarm.reset_routine import Box, DropResetConfig, DropResult, pick_and_drop
from uarm.safety import load_safety_geometry

RESET_MODES = ("place", "drop")


def _mm(metres) -> tuple[float, ...]:
    return tuple(round(float(m) * 1000.0, 6) for m in metres)


def safety_move_box_mm() -> Box:
    """The move box of the one safety geometry (``uarm.safety``, the ROS learner's too), mm above the table."""
    geometry = load_safety_geometry()
    return Box(_mm(geometry.move_low), _mm(geometry.move_high))


def safety_start_mm() -> tuple[float, float, float]:
    return _mm(load_safety_geometry().home_above_table)


@dataclass(frozen=True)
class ReacherConfig:
    """The paper's robot setting; lengths in mm, boxes in the robot frame."""

    # Motion range of the tip, limited "for safety and to avoid moving the target within an episode": the
    # safety geometry's move box (its floor 5 mm above the 25 mm cube's top, so the cup never pushes the cube),
    # x, y and height above the table; the start pose is the geometry's too.
    move_box_mm: Box = field(default_factory=lambda: safety_move_box_mm())
    start_mm: tuple[float, float, float] = field(default_factory=lambda: safety_start_mm())  # above the table
    max_step_mm: float = 15.0  # an action of 1 on an axis moves the target this far
    move_speed_mm_per_s: float = 150.0
    # 30 mm: with the 25 mm cube the tip can come within 17.5 mm of the centre, so success needs the tip
    # over the cube (within ~24 mm horizontally at the floor) yet tolerates calibration error on the robot.
    distance_threshold_mm: float = DEFAULT_THRESHOLD_MM
    episode_steps: int = 200
    reset_mode: str = "place"
    cube_xy: Box = Box((175.0, -95.0), (265.0, 95.0))  # where "place" puts the cube
    drop: DropResetConfig = field(default_factory=DropResetConfig)

    def __post_init__(self) -> None:
        if self.reset_mode not in RESET_MODES:
            raise ValueError(f"reset_mode must be one of {RESET_MODES}, got {self.reset_mode!r}")
        if self.distance_threshold_mm <= 0 or self.max_step_mm <= 0 or self.episode_steps < 1:
            raise ValueError("distance_threshold_mm and max_step_mm must be > 0 and episode_steps >= 1")
        low, high = self.move_box_mm.low, self.move_box_mm.high
        if not all(lo <= v <= hi for v, lo, hi in zip(self.start_mm, low, high, strict=True)):
            raise ValueError(f"start_mm {tuple(self.start_mm)} lies outside the move box {tuple(low)}..{tuple(high)}")


class ReacherTask:
    """Stateless apart from its config: the twin holds the physics, the caller holds the generator."""

    def __init__(self, config: ReacherConfig) -> None:
        self.config = config
        self.last_reset: DropResult | None = None

    def tip_box(self, twin: UArmTwin) -> Box:
        lift = np.array([0.0, 0.0, twin.table_height_mm])
        box = self.config.move_box_mm
        return Box(tuple(np.add(box.low, lift)), tuple(np.add(box.high, lift)))

    def start_mm(self, twin: UArmTwin) -> np.ndarray:
        x, y, z = self.config.start_mm
        return np.array([x, y, twin.table_height_mm + z])

    def initialize_episode(self, twin: UArmTwin, random: np.random.Generator) -> None:
        start = self.start_mm(twin)
        if self.config.reset_mode == "drop":
            self.last_reset = pick_and_drop(
                twin,
                twin.cube_position_mm,
                random,
                start,
                twin.table_height_mm,
                twin.cube_size_mm,
                self.config.drop,
            )
            if self.last_reset.success:
                return
        # "place", or a drop reset that gave up: a fresh scene with the cube teleported.
        x, y = self.config.cube_xy.sample(random)
        yaw = random.uniform(-45.0, 45.0)
        twin.reset(home_mm=tuple(start), cube_xy_mm=(x, y))
        twin.place_cube(x, y, yaw)

    def target_for_action(self, twin: UArmTwin, action: np.ndarray) -> np.ndarray:
        """The bounded Cartesian move: last commanded target + action * max step, kept in the tip box."""
        return self.tip_box(twin).clip(twin.commanded_target_mm() + action * self.config.max_step_mm)

    def distance_mm(self, twin: UArmTwin) -> float:
        return float(np.linalg.norm(twin.position_mm() - twin.cube_position_mm()))

    def get_reward(self, twin: UArmTwin) -> tuple[float, float, bool]:
        # The same reward object the ROS target node uses on the robot.
        result = ReachReward(self.config.distance_threshold_mm)(twin.position_mm(), twin.cube_position_mm())
        return result.reward, result.distance_mm, result.success

    STATE_MARGIN_MM = 20.0  # the tip can lag or overshoot its clipped target; a dropped cube can roll

    def state_bounds_m(self, twin: UArmTwin) -> tuple[np.ndarray, np.ndarray]:
        """Where the state lies (tip xyz then cube xyz, metres): the tip box and the boxes where a reset leaves
        the cube, each widened by ``STATE_MARGIN_MM``. The state space's declared bounds, which a state agent can
        scale its inputs by."""
        tip = self.tip_box(twin)
        table, size = twin.table_height_mm, twin.cube_size_mm
        placed = (self.config.cube_xy, self.config.drop.accepted_xy)  # "place" and "drop" resets
        cube_low = np.min([box.low for box in placed], axis=0)
        cube_high = np.max([box.high for box in placed], axis=0)
        low = np.array([*tip.low, *cube_low, table]) - self.STATE_MARGIN_MM
        high = np.array([*tip.high, *cube_high, table + size]) + self.STATE_MARGIN_MM
        return (low / 1000.0).astype(np.float32), (high / 1000.0).astype(np.float32)

    @staticmethod
    def get_state(twin: UArmTwin) -> np.ndarray:
        """Tip xyz then cube xyz, metres in the robot frame: (6,) float32, fresh memory, nothing rendered."""
        return (np.concatenate([twin.position_mm(), twin.cube_position_mm()]) / 1000.0).astype(np.float32)

    @staticmethod
    def get_observation(twin: UArmTwin, image_size: int) -> np.ndarray:
        """Top then front camera, RGB, channels first: (6, image_size, image_size) uint8, fresh memory."""
        views = [twin.render(name, image_size, image_size) for name in ("top", "front")]
        return np.concatenate([view.transpose(2, 0, 1) for view in views], axis=0)


TASKS: dict[str, Callable[..., ReacherConfig]] = {}


def register_task(name: str) -> Callable[[Callable[..., ReacherConfig]], Callable[..., ReacherConfig]]:
    def decorator(factory: Callable[..., ReacherConfig]) -> Callable[..., ReacherConfig]:
        TASKS[name] = factory
        return factory

    return decorator


@register_task("reacher")
def reacher(**overrides: object) -> ReacherConfig:
    """The paper's uArm reacher, cube teleported at reset (fast)."""
    return replace(ReacherConfig(), **overrides)


# reacher_easy, as DMC has reacher-easy beside reacher-hard: a wider success sphere, a lower ceiling and a lower
# start, so random exploration meets the reward more often. Task parameters, each overridable like any other.
EASY_THRESHOLD_MM = 50.0
EASY_CEILING_MM = 80.0  # the move box's top, above the table
EASY_START_HEIGHT_MM = 70.0


@register_task("reacher_easy")
def reacher_easy(**overrides: object) -> ReacherConfig:
    """The uArm reacher made easier: threshold 50 mm, ceiling 80 mm, start 70 mm above the table (cube teleported)."""
    box = safety_move_box_mm()
    x, y, _ = safety_start_mm()
    easy = ReacherConfig(distance_threshold_mm=EASY_THRESHOLD_MM,
                         move_box_mm=Box(box.low, (*box.high[:2], EASY_CEILING_MM)),
                         start_mm=(x, y, EASY_START_HEIGHT_MM))
    return replace(easy, **overrides)


@register_task("reacher_drop")
def reacher_drop(**overrides: object) -> ReacherConfig:
    """The paper's uArm reacher with the physical pick-and-drop reset."""
    return replace(ReacherConfig(reset_mode="drop"), **overrides)
