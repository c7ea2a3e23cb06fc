"""The reacher as a Gymnasium env over ROS topics (the step protocol of DESIGN.md).

step(a): publish the bounded relative move a * max_step on MOVE, stamped t; wait for the COMMAND_RESULT of
t (the driver's reached pose and its stamp); then take the first small frame of each camera and the first
reward stamped after that pose. reset(): call the reset service, then wait for fresh frames. The node spins
in a background thread; the caller's thread only waits on conditions with timeouts.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, replace
from typing import Any

import gymnasium as gym
import numpy as np
import rclpy
from geometry_msgs.msg import Vector3Stamped
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from ros_nodes import contract
from ros_nodes.clock_offset import ClockOffset, ClockProbe, check_offset
from ros_nodes.images import from_msg
from ros_nodes.learner_status import LearnerStatus
from ros_nodes.link_meter import LinkMeter
from ros_nodes.params import motion_setting
from ros_nodes.reset_call import ResetCaller
from ros_nodes.service_call import ServiceTimeout, ServiceUnavailable, call_or_none
from ros_nodes.step_deadline import check_step_deadline
from ros_nodes.step_timing import StepTiming
from ros_nodes.waiting import Mailbox
from sslrl_core.errors import EnvFault
from sslrl_core.settings import check_settings, setting
from uarm.motion_limits import MAX_STEP_M

_MM = 1000.0


class RosTimeout(EnvFault):
    """A message the step protocol needs did not arrive in time; the message names it."""


_FAULT_ACTIONS = {
    "link": "check the arm's USB cable, port and driver log",
    "power": "switch on the arm's 12 V supply",
}


class NoTarget(EnvFault):
    """The target node could not be sure where the cube is (two cube-sized blobs, a blob at the image edge or
    under the arm, no cube in view): the step's reward would be a guess, so it is not a transition. The workspace
    cuts the episode there and retries with a reset, as for any transient fault."""


class ArmFault(EnvFault):
    """The driver reported a link loss or no power for a move: the step did not happen as commanded, and no
    retry clears it (``needs_operator``): the learner latches the arm's stop and waits for ``sslrl resume``."""

    def __init__(self, message: str, action: str = "") -> None:
        super().__init__(message, action=action, needs_operator=True)


@dataclass(frozen=True)
class ReacherEnvConfig:
    """The reacher over topics; its settings are learner parameters (``ros_nodes.learner_node``)."""

    image_size: int = 100
    """Side of the small camera frames (the run's image_size: the learner sets it from the preset)."""
    episode_steps: int = setting(200, help="steps per episode", unit="steps", low=1, flag=None)
    max_step_m: float = motion_setting(MAX_STEP_M, flag=None)  # the driver's bound: it refuses larger steps
    step_timeout_s: float = setting(5.0, help="how long one step may wait for its result, frames and reward",
                                    unit="s", low=0, low_open=True, flag=None)
    reset_timeout_s: float = setting(120.0, help="how long one reset may take before it counts as a fault",
                                     unit="s", low=0, low_open=True, flag=None)
    reset_reply_s: float = setting(5.0, help="how long a reset waits for the reset service's reply before it reads "
                                             "the reset's outcome on /reset/outcome (a reply lost in a link cut), "
                                             "and calls again if the request never arrived; well below "
                                             "reset_timeout_s", unit="s", low=0, low_open=True, flag=None)
    reset_wait_s: float = setting(20.0, help="how long a reset waits for the reset service to appear before it "
                                             "counts as a fault", unit="s", low=0, low_open=True, flag=None)
    step_period_s: float = setting(0.0, help="control period: moves are sent on this cycle (0: as soon as the "
                                             "step is ready)", unit="s", low=0, flag=None)
    late_step_margin: float = setting(0.25, help="a step is late when its period exceeds step_period_s by this "
                                                 "fraction (step_period_s 0: when it takes over half of "
                                                 "step_timeout_s); late steps are warned about and counted",
                                      unit="fraction", low=0, flag=None)
    clock_probe_s: float = setting(0.0, help="how long to probe the robot host's clock at start (0: the robot runs "
                                             "on this host, one clock); `sslrl up --role learner` sets it",
                                   unit="s", low=0, flag=None)
    allow_clock_offset: bool = setting(False, help="start even when the robot host's clock is over 50 ms off (the "
                                                   "offset is applied to its stamps either way)", flag=None)

    def __post_init__(self) -> None:
        check_settings(self, "reacher env option")
        if self.reset_reply_s >= self.reset_timeout_s:
            raise ValueError(f"reacher env option reset_reply_s ({self.reset_reply_s:g} s) must be below "
                             f"reset_timeout_s ({self.reset_timeout_s:g} s)")


def open_node(node_name: str, args: list[str] | None = None) -> tuple[Context, Node]:
    """A node in a context of its own, without rclpy's signal handlers: Ctrl-C reaches the training loop, which
    checkpoints and closes the env."""
    context = Context()
    rclpy.init(args=args, context=context, signal_handler_options=SignalHandlerOptions.NO)
    return context, Node(node_name, context=context)


def close_node(context: Context, node: Node, env: RosReacherEnv | None = None) -> None:
    """Close what ``open_node`` opened: the env built on the node (which then owns it), or the node alone."""
    if env is not None:
        env.close()
    elif context.ok():
        node.destroy_node()
        context.try_shutdown()


class RosReacherEnv(gym.Env):
    """``config`` (or keyword overrides of its fields); ``node``: the caller's node (from ``open_node``), whose
    parameters it read the config from; else the env opens a node named ``node_name`` with ``args``."""

    metadata = {"render_modes": []}

    def __init__(self, config: ReacherEnvConfig | None = None, *, node: Node | None = None,
                 node_name: str = "learner_env", args: list[str] | None = None, **overrides: Any) -> None:
        config = replace(config or ReacherEnvConfig(), **overrides)
        self.config = config
        self.image_size = config.image_size
        self.max_step_m = config.max_step_m
        self.episode_steps = config.episode_steps
        self.step_timeout_s = config.step_timeout_s
        self.reset_timeout_s = config.reset_timeout_s
        self.reset_wait_s = config.reset_wait_s
        self.step_period_s = config.step_period_s  # > 0: moves are sent on this fixed cycle (the control period)
        image_size = config.image_size
        self._next_step_at: float | None = None
        self.frame_stack = 1
        self.action_repeat = 1
        self.observation_space = gym.spaces.Box(0, 255, (3 * len(contract.CAMERAS), image_size, image_size), np.uint8)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (3,), np.float32)
        self._mail = Mailbox(RosTimeout)
        self._cond = self._mail.cond  # the pause switch waits on the same condition
        self._frames: dict[str, Any] = {}
        self._results: dict[str, Any] = {}
        self._reward = None
        self._paused = False  # /learner/pause: a paused step() sends nothing until resumed
        self._latched = False  # the driver's stop latch (LATCH): a step sends nothing while it is engaged
        self._latch_engaged_seen = 0  # engaged LATCH messages received (a hold waits for one after its e-stop)
        self.latch_message = ""
        self._t = 0
        if node is None:
            self.context, self.node = open_node(node_name, args)
        else:
            self.context, self.node = node.context, node
        self.link = LinkMeter()  # bytes per second each way, of every message this env receives and publishes
        self.move_pub = self.node.create_publisher(contract.MOVE.type, contract.MOVE.name, contract.MOVE.qos_pub)
        for camera in contract.CAMERAS:
            self._subscribe(contract.image_small(camera), lambda m, c=camera: self._store(self._frames, c, m))
        self._subscribe(contract.COMMAND_RESULT, self._on_result)
        self._subscribe(contract.REWARD, self._on_reward)
        self._subscribe(contract.LATCH, self._on_latch)
        self.watchdog_timeout_s: float | None = None  # the driver's bound, from its status (check_step_deadline)
        self._subscribe(contract.DRIVER_STATUS, self._on_driver_status)
        self.resetter = ResetCaller(self.node, config.reset_reply_s, meter=self.link)  # survives a lost reply
        self.reset_client = self.resetter.client
        self.estop_client = self.node.create_client(contract.ARM_ESTOP.type, contract.ARM_ESTOP.name)
        self.node.create_service(contract.LEARNER_PAUSE.type, contract.LEARNER_PAUSE.name, self._on_pause)
        self.status = LearnerStatus(self.node, meter=self.link)
        self.timing = StepTiming(margin=config.late_step_margin, warn=self.node.get_logger().warning)
        """Late steps (warned at most every 10 s) and the step durations' p50 / p95."""
        self.status.extra = self._timing_values
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._spinner = threading.Thread(target=self.executor.spin, name="ros-env-executor", daemon=True)
        self._spinner.start()
        self.clock_offset: ClockOffset | None = None  # the robot host's clock - ours (measure_clock_offset)
        self._clock_probe = ClockProbe(self.node) if config.clock_probe_s > 0 else None
        self.stats = {"steps": 0, "refused_moves": 0, "latched_waits": 0, "step_wait_s": 0.0, "arm_faults": 0,
                      "no_target": 0, "operator_holds": 0}

    # --- callbacks --------------------------------------------------------------------------------------
    def _subscribe(self, topic: contract.Topic, callback) -> None:
        def metered(msg) -> None:
            self.link.received(msg)
            callback(msg)

        self.node.create_subscription(topic.type, topic.name, metered, topic.qos_sub)

    def _store(self, table: dict, key: str, msg) -> None:
        self._mail.update(lambda: table.__setitem__(key, msg))

    def _on_result(self, msg) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        self._store(self._results, values.get("command_stamp", ""), msg)

    def _on_pause(self, request, response):
        with self._cond:
            self._paused = bool(request.data)
            self._cond.notify_all()
        response.success = True
        response.message = "learner paused" if request.data else "learner resumed"
        self.node.get_logger().warning(response.message)
        return response

    def _on_latch(self, msg) -> None:
        engaged = msg.level != msg.OK
        with self._cond:
            if engaged and not self._latched:
                self.node.get_logger().warning(f"the arm's stop latch is engaged, waiting: {msg.message}")
            elif self._latched and not engaged:
                self.node.get_logger().warning("the arm's stop latch was released: continuing")
            self._latched = engaged
            self._latch_engaged_seen += engaged
            self.latch_message = msg.message
            self._cond.notify_all()

    @property
    def paused(self) -> bool:
        return self._paused

    @property
    def latched(self) -> bool:
        return self._latched

    def _wait_while_paused(self, hold: tuple[str, str] | None = None) -> bool:
        """Block while paused or while the stop latch is engaged; True if it had to wait. ``hold``: (what
        happened, what to do) when the learner engaged the latch itself for a fault that needs a person."""
        waited = False
        with self._cond:
            while self._paused or self._latched:
                if not waited:
                    if self._latched and hold is not None:
                        self.status.publish("latched", f"{hold[0]}; the learner engaged the arm's stop latch",
                                            {"action": f"{hold[1]}, then `sslrl resume`"})
                    elif self._latched:
                        self.status.publish("latched", f"the arm's stop latch is engaged: {self.latch_message}",
                                            {"action": "clear the cause, then `sslrl resume`"})
                    else:
                        self.status.publish("paused", "paused by /learner/pause",
                                            {"action": "`sslrl resume` (or /learner/pause false)"})
                waited = True
                self._cond.wait(0.5)  # woken by resume / release; the slice keeps Ctrl-C responsive
        if waited:
            self.timing.restart()
            self.status.publish("running", "resumed")
        return waited

    def hold_for_operator(self, reason: str, action: str) -> bool:
        """A fault that needs a person (the workspace's call): engage the driver's latched stop (ARM_ESTOP) so
        the arm is held, say on /learner/status what happened and what to do, and block until the latch is
        released (``sslrl resume``). False, at once, when the driver did not confirm the stop."""
        with self._cond:
            seen = self._latch_engaged_seen
        reply = self._call(self.estop_client, contract.ARM_ESTOP, self.step_timeout_s)
        if reply is None or not reply.success:
            detail = "did not answer" if reply is None else f"failed: {reply.message}"
            self.status.publish("fault", f"{reason}; the arm's stop could not be engaged ({contract.ARM_ESTOP.name} "
                                         f"{detail})", {"action": f"{action}; is the driver running?"})
            return False
        self.stats["operator_holds"] += 1
        with self._cond:
            # The latch topic shows it engaged after the e-stop: only a release after that one ends the hold.
            self._cond.wait_for(lambda: self._latch_engaged_seen > seen, timeout=self.step_timeout_s)
            self._latched = True  # the e-stop said so, even if its topic is late
        self._wait_while_paused(hold=(reason, action))
        self._next_step_at = None
        return True

    def measure_clock_offset(self) -> ClockOffset | None:
        """The robot host's clock against ours (``clock_probe_s`` > 0: the robot runs on another host), applied
        from then on wherever a stamp of the robot host is compared with our clock. Logs it; warns above 5 ms;
        a one-line ValueError above 50 ms (unless ``allow_clock_offset``) or when the robot host never answered."""
        if self._clock_probe is None:
            return None
        offset = self._clock_probe.measure(self.config.clock_probe_s)
        if offset is None:
            raise ValueError(f"the robot host's clock did not answer on {contract.CLOCK_REPLY.name} in "
                             f"{self.config.clock_probe_s:g} s: start its side first (`sslrl up STACK --role robot`) "
                             "and check --robot-host and `sslrl doctor --network`")
        warning = check_offset(offset, self.config.allow_clock_offset)
        self.clock_offset = offset
        if warning:
            self.node.get_logger().warning(warning)
        else:
            self.node.get_logger().info(offset.describe())
        return offset

    def check_step_deadline(self, wait_s: float = 3.0) -> str | None:
        """The step cycle against the driver's watchdog bound (read from its status, waiting up to ``wait_s``):
        the warning line (also logged) when the cycle does not fit well inside it (``ros_nodes.step_deadline``)."""
        with self._cond:
            self._cond.wait_for(lambda: self.watchdog_timeout_s is not None, timeout=wait_s)
            watchdog = self.watchdog_timeout_s
        if watchdog is None:
            self.node.get_logger().info(f"the driver's watchdog_timeout_s was not on {contract.DRIVER_STATUS.name} "
                                        f"within {wait_s:g} s: the step cycle is not checked against it")
            return None
        round_trip = self.clock_offset.delay_s if self.clock_offset is not None else 0.0
        warning = check_step_deadline(watchdog, self.step_period_s, self.config.late_step_margin, round_trip)
        if warning:
            self.node.get_logger().warning(warning)
        return warning

    @property
    def _offset_ns(self) -> int:
        return self.clock_offset.offset_ns if self.clock_offset is not None else 0

    def _call(self, client, service: contract.Service, timeout_s: float):
        """A service's response, or None when it did not appear or answer within the timeout."""
        return call_or_none(client, service.type.Request(), timeout_s)

    def _timing_values(self) -> dict[str, Any]:
        summary = self.timing.summary()
        values = {k: summary[k] for k in ("late_steps", "step_p50_s", "step_p95_s")}
        if self.clock_offset is not None:
            values["clock_offset_s"] = self.clock_offset.offset_s
        values.update({k: round(v, 1) for k, v in self.link.rates().items()})  # rx_bytes_per_s, tx_bytes_per_s
        return values

    def summary(self) -> dict[str, Any]:
        """The run's env statistics: counts (reset_retries: resets called again because the request was lost,
        reset_replies_lost: outcomes read from /reset/outcome), and the step timing (late_steps, step_p50_s, step_p95_s,
        step_period_median_s)."""
        return {**self.stats, "reset_retries": self.resetter.retries, "reset_replies_lost": self.resetter.recovered,
                **self.timing.summary()}

    def _on_driver_status(self, msg) -> None:
        for status in msg.status:
            value = next((kv.value for kv in status.values if kv.key == "watchdog_timeout_s"), None)
            if value is not None:
                self._mail.update(lambda v=float(value): setattr(self, "watchdog_timeout_s", v))

    def _on_reward(self, msg) -> None:
        self._mail.update(lambda: setattr(self, "_reward", msg))

    # --- observation assembly -------------------------------------------------------------------------
    def _frames_after(self, since_ns: int, timeout_s: float) -> np.ndarray:
        def ready():
            msgs = [self._frames.get(c) for c in contract.CAMERAS]
            if all(m is not None and contract.stamp_to_ns(m.header.stamp) > since_ns for m in msgs):
                return msgs
            return None

        msgs = self._mail.wait(ready, timeout_s, f"frames of {', '.join(contract.CAMERAS)} stamped after the pose")
        views = []
        for msg in msgs:
            image = from_msg(msg)
            if image.shape[:2] != (self.image_size, self.image_size):
                raise ValueError(f"small frames are {image.shape[1]}x{image.shape[0]}, the learner expects "
                                 f"{self.image_size}x{self.image_size}: set the camera's small_size")
            views.append(image.transpose(2, 0, 1))
        return np.ascontiguousarray(np.concatenate(views, axis=0))

    def _reward_after(self, since_ns: int) -> dict[str, str]:
        def ready():
            r = self._reward
            return r if r is not None and contract.stamp_to_ns(r.header.stamp) >= since_ns else None

        msg = self._mail.wait(ready, self.step_timeout_s, f"a reward on {contract.REWARD.name} computed after the pose")
        return {kv.key: kv.value for kv in msg.status[0].values}

    # --- Gymnasium API ------------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._wait_while_paused()  # the reset moves the arm too
        try:
            success, message = self.resetter.call(self.reset_timeout_s, self.reset_wait_s, self._offset_ns)
        except ServiceUnavailable:
            raise RosTimeout(f"{contract.RESET.name} is not available: is the reset node running?") from None
        except ServiceTimeout:
            raise RosTimeout(f"{contract.RESET.name} did not finish in {self.reset_timeout_s} s") from None
        if not success:
            raise EnvFault(f"the reset failed: {message}",  # the workspace retries it after a backoff
                           action="none unless it repeats: then put the cube back inside the pickable area")
        self._t = 0
        self._next_step_at = None  # the cycle restarts after a reset
        self.timing.restart()
        now = contract.stamp_to_ns(self.node.get_clock().now().to_msg()) + self._offset_ns  # on the robot's clock
        return self._frames_after(now, self.step_timeout_s), {"reset": message}

    def step(self, action):
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (3,) or not np.all(np.isfinite(action)):
            raise ValueError(f"action must be 3 finite numbers in [-1, 1], got {action}")
        if np.any(np.abs(action) > 1.0 + 1e-6):
            raise ValueError(f"action outside [-1, 1]: {action}")
        if self._wait_while_paused():
            self._next_step_at = None  # the control cycle restarts after a pause or a released stop
        if self.step_period_s > 0 and self._next_step_at is not None:
            delay = self._next_step_at - time.monotonic()
            if delay > 0:
                time.sleep(delay)  # keep the control cycle: this wait is the real-time schedule itself
        t0 = time.monotonic()
        if self.step_period_s > 0:
            self._next_step_at = max(t0, self._next_step_at or t0) + self.step_period_s
        msg = Vector3Stamped()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.header.frame_id = contract.BASE_FRAME
        msg.vector.x, msg.vector.y, msg.vector.z = (float(a) * self.max_step_m for a in action)
        key = contract.stamp_to_str(msg.header.stamp)
        self.move_pub.publish(msg)
        self.link.sent(msg)
        result = self._mail.wait(lambda: self._results.pop(key, None), self.step_timeout_s,
                            f"the driver's result for move {key}")
        values = {kv.key: kv.value for kv in result.values}
        reason = values.get("reason", "")
        if reason in contract.FAULT_REASONS:  # not a transition: the workspace cuts the episode and retries
            self.stats["arm_faults"] += 1
            raise ArmFault(f"the arm reported a {reason} fault for move {key}: {result.message}",
                           action=_FAULT_ACTIONS[reason])
        if result.level != result.OK:
            self.stats["refused_moves"] += 1
            if values.get("latch") == "engaged":
                self.stats["latched_waits"] += 1  # the next step waits for the release before it sends anything
                with self._cond:
                    self._latched = True
        if "reached_stamp" in values:
            since = contract.str_to_ns(values["reached_stamp"])
        else:
            since = contract.stamp_to_ns(msg.header.stamp) + self._offset_ns  # our clock -> the robot's
        obs = self._frames_after(since, self.step_timeout_s)
        reward_values = self._reward_after(since)
        if reward_values.get("target_found") != "True":
            self.stats["no_target"] += 1
            raise NoTarget(f"no target for step {self._t + 1}: {reward_values.get('target_reason', 'no cube found')}",
                           action="none unless it repeats: then clear the table of red objects and keep the cube "
                                  "in the camera's view")
        self._t += 1
        self.stats["steps"] += 1
        end = time.monotonic()
        self.stats["step_wait_s"] += end - t0
        self.timing.record(t0, end, self.step_period_s, self.step_timeout_s)
        info = {"distance_mm": float(reward_values["distance_m"]) * _MM,
                "success": reward_values["success"] == "True",
                "target_found": reward_values["target_found"] == "True",
                "move": result.message}
        if "x" in values:
            info["tool_position_m"] = [float(values[a]) for a in "xyz"]
        return obs, float(reward_values["reward"]), False, self._t >= self.episode_steps, info

    def state_dict(self) -> dict[str, Any]:
        return {}  # the randomness of a robot episode lives in the reset node and the world

    def load_state_dict(self, state: dict[str, Any]) -> None:
        return None

    def close(self) -> None:
        if self.context.ok():
            self.executor.shutdown()
            self._spinner.join(timeout=5.0)
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.context)
