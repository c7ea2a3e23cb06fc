"""``sslrl doctor --network lan|wifi [--peer HOST]``: the checks of a stack split over a link, on either host.

The network's Fast DDS profile parses and carries UDPv4 only (no shared memory across hosts); Fast DDS loads it
without an XML error; the kernel allows the socket buffers it asks for (``net.core.rmem_max`` / ``wmem_max``: a
smaller limit silently caps them); and, with ``--peer`` (on the learner host, the robot host's address), the robot
host's launcher answers the clock probe over the link, which proves discovery and both directions, and gives the
clock offset that the learner will apply.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import threading
import xml.etree.ElementTree as ET
from pathlib import Path

from sslrl.bringup.doctor import CheckResult

_NS = {"dds": "http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles"}
SYSCTL = Path("/proc/sys/net/core")


def profile_buffers(profile: Path) -> tuple[list[str], int, int]:
    """(the transport types, the largest receive and send buffer sizes in bytes) that ``profile`` asks for;
    a ValueError naming the file when it is no Fast DDS profile."""
    try:
        root = ET.parse(profile).getroot()
    except (OSError, ET.ParseError) as exc:
        raise ValueError(f"{profile}: not a readable Fast DDS profile ({exc})") from None
    kinds = [t.text.strip() for t in root.iterfind(".//dds:transport_descriptor/dds:type", _NS) if t.text]

    def largest(*tags: str) -> int:
        sizes = [int(e.text) for tag in tags for e in root.iterfind(f".//dds:{tag}", _NS) if e.text]
        return max(sizes, default=0)

    return kinds, largest("receiveBufferSize", "listenSocketBufferSize"), largest("sendBufferSize",
                                                                                  "sendSocketBufferSize")


def check_profile(network: str, profile: Path) -> tuple[list[CheckResult], int, int]:
    try:
        kinds, receive, send = profile_buffers(profile)
    except ValueError as exc:
        return [CheckResult(f"profile {network}", False, str(exc), "restore it from the repository")], 0, 0
    if kinds != ["UDPv4"]:
        return [CheckResult(f"profile {network}", False, f"{profile} declares transports {kinds}",
                            "one UDPv4 transport only: shared memory does not cross hosts")], receive, send
    return [CheckResult(f"profile {network}", True, f"{profile}: UDPv4 only, buffers {receive} B receive, "
                                                    f"{send} B send")], receive, send


def check_profile_loads(network: str, profile: Path, timeout_s: float = 30.0) -> CheckResult:
    """Fast DDS takes the profile when a node starts: an element it does not know is an XMLPARSER error on
    stderr, after which the node runs on Fast DDS's defaults (with shared memory and 212 KB buffers) all the same.
    (A file that is not XML at all it skips in silence: ``check_profile`` parses it first.)"""
    from ros_nodes.launcher import network_environment, stack_environment

    env = stack_environment(network={**network_environment(network, []), "FASTRTPS_DEFAULT_PROFILES_FILE":
                                     str(profile)})
    code = "import rclpy; rclpy.init(); n = rclpy.create_node('sslrl_doctor_profile'); n.destroy_node(); " \
           "rclpy.shutdown(); print('node up')"
    try:
        proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=timeout_s)
    except subprocess.TimeoutExpired:
        return CheckResult("profile loads", False, f"a node with the {network} profile did not start in "
                                                   f"{timeout_s:g} s", "see the node's output: run `sslrl up` once")
    output = re.sub(r"\x1b\[[0-9;]*m", "", proc.stdout + proc.stderr)  # Fast DDS colours its log lines
    errors = [line.strip() for line in output.splitlines() if "XMLPARSER" in line or "Error" in line]
    if proc.returncode != 0 or "node up" not in proc.stdout or errors:
        detail = errors[0] if errors else (proc.stderr.strip().splitlines() or ["no output"])[-1]
        return CheckResult("profile loads", False, f"Fast DDS: {detail}", "restore the profile from the repository")
    return CheckResult("profile loads", True, "a node started with it, no XML errors")


def check_kernel_buffers(receive: int, send: int, sysctl: Path = SYSCTL) -> CheckResult:
    limits = {}
    for name in ("rmem_max", "wmem_max"):
        try:
            limits[name] = int((sysctl / name).read_text())
        except (OSError, ValueError):
            return CheckResult("kernel socket buffers", False, f"cannot read {sysctl / name}",
                               "run on Linux, or check the limits by hand")
    short = [f"net.core.{name} is {limits[name]} < {want}" for name, want in (("rmem_max", receive),
                                                                               ("wmem_max", send))
             if limits[name] < want]
    if short:
        need = max(receive, send)
        return CheckResult("kernel socket buffers", False, "; ".join(short) + " (the profile's buffers are capped "
                           "there: frames are lost in bursts)",
                           f"sudo sysctl -w net.core.rmem_max={need} net.core.wmem_max={need}, and put both in "
                           "/etc/sysctl.d/60-sslrl.conf to keep them")
    return CheckResult("kernel socket buffers", True,
                       f"net.core.rmem_max {limits['rmem_max']} >= {receive}, wmem_max {limits['wmem_max']} >= {send}")


def check_peer(network: str, peer: str, timeout_s: float) -> CheckResult:
    """The robot host's launcher answers clock probes over the link (from this process, with the network's
    profile and ``peer`` as static peer)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from ros_nodes.clock_offset import REFUSE_OFFSET_S, WARN_OFFSET_S, ClockProbe
    from ros_nodes.launcher import network_environment, stack_environment

    os.environ.update({k: v for k, v in stack_environment(network=network_environment(network, [peer])).items()
                       if k.startswith(("ROS_", "FASTRTPS"))})
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("sslrl_doctor_network", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        offset = ClockProbe(node).measure(timeout_s)
    finally:
        executor.shutdown()
        thread.join(timeout=5.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    if offset is None:
        return CheckResult(f"peer {peer}", False, f"no answer to the clock probe in {timeout_s:g} s",
                           f"start `sslrl up STACK --role robot --network {network}` on {peer}; check the address, "
                           "that UDP ports 7400-7500 pass the firewalls, and ROS_DOMAIN_ID on both hosts")
    result = CheckResult(f"peer {peer}", True, f"answers: {offset.describe()}")
    surely = abs(offset.offset_s) - offset.error_bound_s  # as the learner judges it (check_offset)
    if surely > WARN_OFFSET_S:
        over = "refuses" if surely > REFUSE_OFFSET_S else "warns"
        return CheckResult(f"peer {peer}", False, f"answers, but {offset.describe()}: the learner {over} at start",
                           "synchronise both hosts' clocks (chrony against the same server)",
                           required=surely > REFUSE_OFFSET_S)
    return result


def network_checks(network: str, peer: str | None, peer_seconds: float = 10.0,
                   profile: Path | None = None) -> list[CheckResult]:
    """``profile``: another file than the network's shipped one (config/ros/fastdds_NETWORK.xml)."""
    from ros_nodes.launcher import NETWORK_PROFILES

    profile = profile or NETWORK_PROFILES[network]
    results, receive, send = check_profile(network, profile)
    if results[0].ok:
        results.append(check_profile_loads(network, profile))
        results.append(check_kernel_buffers(receive, send))
    if peer:
        results.append(check_peer(network, peer, peer_seconds))
    return results
