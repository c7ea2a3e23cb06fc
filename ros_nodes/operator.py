"""The operator's commands without any ROS CLI: ``sslrl estop``, ``sslrl resume``, ``sslrl pump off``,
``sslrl home``. Each is a short-lived rclpy client in its own context; it prints one line saying what happened.

Exit codes: 0 done; 1 the arm's driver answered but refused or failed; 3 the service or topic did not answer
within the timeout (is the stack running, with the same ROS_DOMAIN_ID?).
"""

from __future__ import annotations

import os
import sys
import threading
import time
from dataclasses import dataclass

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from ros_nodes import contract
from ros_nodes.launcher import stack_environment
from ros_nodes.service_call import call_or_none

DONE, FAILED, NO_ANSWER = 0, 1, 3


@dataclass
class Outcome:
    code: int
    message: str


class OperatorClient:
    """One node in its own context, spinning in a thread, for a few calls."""

    def __init__(self, timeout_s: float = 10.0, network: dict[str, str] | None = None) -> None:
        """``network``: the link's environment (``sslrl estop --robot-host HOST``), over this process's."""
        os.environ.update({k: v for k, v in stack_environment(network=network).items()
                           if k.startswith(("ROS_", "FASTRTPS"))})
        self.timeout_s = timeout_s
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(f"sslrl_operator_{os.getpid()}", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self.executor.spin, name="operator-executor", daemon=True)
        self._thread.start()

    def call(self, service: contract.Service, request, timeout_s: float | None = None):
        """The response, or None when the service did not appear or answer within the timeout."""
        timeout = self.timeout_s if timeout_s is None else timeout_s
        client = self.node.create_client(service.type, service.name)
        try:
            return call_or_none(client, request, timeout)
        finally:
            self.node.destroy_client(client)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=1.0)
        self._thread.join(timeout=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _learner_pause(client: OperatorClient, pause: bool) -> str:
    # The learner is optional (a stack without one, a jog session): a short wait, then say so.
    reply = client.call(contract.LEARNER_PAUSE, contract.LEARNER_PAUSE.type.Request(data=pause),
                        timeout_s=min(2.0, client.timeout_s))
    return reply.message if reply is not None else "not running"


def estop(client: OperatorClient) -> Outcome:
    reply = client.call(contract.ARM_ESTOP, contract.ARM_ESTOP.type.Request())
    if reply is None:
        return Outcome(NO_ANSWER, f"EMERGENCY STOP NOT CONFIRMED: {contract.ARM_ESTOP.name} did not answer in "
                                  f"{client.timeout_s:.0f} s. Is the driver (or twin) running? Cut the arm's power.")
    learner = _learner_pause(client, True)
    if not reply.success:
        return Outcome(FAILED, f"EMERGENCY STOP FAILED: {reply.message}")
    return Outcome(DONE, f"EMERGENCY STOP engaged: arm: {reply.message}; learner: {learner}")


def resume(client: OperatorClient) -> Outcome:
    reply = client.call(contract.ARM_RELEASE, contract.ARM_RELEASE.type.Request())
    if reply is None:
        return Outcome(NO_ANSWER, f"{contract.ARM_RELEASE.name} did not answer in {client.timeout_s:.0f} s: is the "
                                  "driver (or twin) running?")
    learner = _learner_pause(client, False)
    return Outcome(DONE if reply.success else FAILED, f"arm: {reply.message}; learner: {learner}")


def pump(client: OperatorClient, on: bool) -> Outcome:
    reply = client.call(contract.PUMP, contract.PUMP.type.Request(data=on))
    if reply is None:
        return Outcome(NO_ANSWER, f"{contract.PUMP.name} did not answer in {client.timeout_s:.0f} s: is the driver "
                                  "(or twin) running?")
    return Outcome(DONE if reply.success else FAILED, reply.message)


def home(client: OperatorClient, move_timeout_s: float = 30.0, safety_file: str | None = None) -> Outcome:
    """Send the safety geometry's start pose as a GOAL and wait for its COMMAND_RESULT."""
    from geometry_msgs.msg import PointStamped

    from uarm.safety import load_safety_geometry

    target = load_safety_geometry(safety_file)
    home_m = target.home_m()
    results: dict[str, object] = {}
    arrived = threading.Condition()

    def on_result(msg) -> None:
        values = {kv.key: kv.value for kv in msg.values}
        with arrived:
            results[values.get("command_stamp", "")] = msg
            arrived.notify_all()

    client.node.create_subscription(contract.COMMAND_RESULT.type, contract.COMMAND_RESULT.name, on_result,
                                    contract.COMMAND_RESULT.qos_sub)
    pub = client.node.create_publisher(contract.GOAL.type, contract.GOAL.name, contract.GOAL.qos_pub)
    deadline = time.monotonic() + client.timeout_s
    while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    if pub.get_subscription_count() == 0:
        return Outcome(NO_ANSWER, f"nothing subscribes to {contract.GOAL.name} after {client.timeout_s:.0f} s: is "
                                  "the driver (or twin) running?")
    time.sleep(0.2)  # the driver's result publisher must also have matched us (discovery is per endpoint)
    msg = PointStamped()
    msg.header.stamp = client.node.get_clock().now().to_msg()
    msg.header.frame_id = contract.BASE_FRAME
    msg.point.x, msg.point.y, msg.point.z = (float(v) for v in home_m)
    key = contract.stamp_to_str(msg.header.stamp)
    pub.publish(msg)
    with arrived:
        if not arrived.wait_for(lambda: key in results, timeout=move_timeout_s):
            return Outcome(NO_ANSWER, f"no result for the move to the start pose {home_m.round(3).tolist()} m in "
                                      f"{move_timeout_s:.0f} s")
    result = results[key]
    where = {kv.key: kv.value for kv in result.values}
    if result.level == result.OK:
        reached = [round(float(where[a]), 3) for a in "xyz"]
        return Outcome(DONE, f"at the start pose {reached} m ({result.message})")
    return Outcome(FAILED, f"the arm did not go to the start pose {home_m.round(3).tolist()} m: {result.message}")


def run(action: str, timeout_s: float, network: dict[str, str] | None = None, **kwargs) -> int:
    client = OperatorClient(timeout_s, network=network)
    try:
        if action == "estop":
            outcome = estop(client)
        elif action == "resume":
            outcome = resume(client)
        elif action == "pump":
            outcome = pump(client, kwargs["on"])
        elif action == "home":
            outcome = home(client, kwargs.get("move_timeout_s", 30.0), kwargs.get("safety_file"))
        else:
            raise ValueError(f"unknown operator action {action!r}")
    finally:
        client.close()
    print(f"sslrl {action}: {outcome.message}", file=sys.stderr if outcome.code else sys.stdout, flush=True)
    return outcome.code
