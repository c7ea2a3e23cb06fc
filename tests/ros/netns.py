"""Two hosts on one machine: two network namespaces joined by a veth pair (the split stack's test and benchmark,
issue 28). Needs root (``ip netns add``); the namespaces hold the only addresses, nothing is routed out of them."""

from __future__ import annotations

import subprocess
from dataclasses import dataclass

ROBOT_ADDRESS, LEARNER_ADDRESS = "10.228.0.1", "10.228.0.2"


class NamespacesUnavailable(RuntimeError):
    """Network namespaces cannot be made here (not root, or no ``ip``)."""


def ip(*args: str) -> str:
    return subprocess.run(["ip", *args], check=True, capture_output=True, text=True, timeout=10).stdout


def in_namespace(ns: str, *cmd: str) -> list[str]:
    """The command line that runs ``cmd`` inside the namespace ``ns`` (with its own /sys)."""
    return ["ip", "netns", "exec", ns, *cmd]


@dataclass(frozen=True)
class TwoHosts:
    robot: str
    learner: str
    veth_robot: str
    veth_learner: str

    def veth(self, ns: str) -> str:
        """The veth end inside namespace ``ns``."""
        return {self.robot: self.veth_robot, self.learner: self.veth_learner}[ns]

    def interface_bytes(self, ns: str) -> tuple[int, int]:
        """(rx_bytes, tx_bytes) of the veth end in ``ns``, from its kernel counters."""
        stats = f"/sys/class/net/{self.veth(ns)}/statistics"
        out = subprocess.run(in_namespace(ns, "cat", f"{stats}/rx_bytes", f"{stats}/tx_bytes"), check=True,
                             capture_output=True, text=True, timeout=10).stdout.split()
        return int(out[0]), int(out[1])

    def remove(self) -> None:
        for ns in (self.robot, self.learner):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)  # takes its end of the veth along


def make_two_hosts(tag: str) -> TwoHosts:
    """Namespaces sslrl<tag>r (robot, ROBOT_ADDRESS) and sslrl<tag>l (learner, LEARNER_ADDRESS), joined by the veth
    pair v<tag>r / v<tag>l, both up; raises NamespacesUnavailable with the reason where ``ip netns add`` fails."""
    robot, learner = f"sslrl{tag}r", f"sslrl{tag}l"
    try:
        made = subprocess.run(["ip", "netns", "add", robot], capture_output=True, text=True)
    except FileNotFoundError:
        raise NamespacesUnavailable("network namespaces cannot be made here: no `ip` command (iproute2)") from None
    if made.returncode != 0:
        raise NamespacesUnavailable(f"network namespaces cannot be made here (ip netns add: {made.stderr.strip()}); "
                                    "needs root")
    hosts = TwoHosts(robot, learner, f"v{tag}r", f"v{tag}l")
    try:
        ip("netns", "add", learner)
        ip("link", "add", hosts.veth_robot, "type", "veth", "peer", "name", hosts.veth_learner)
        for ns, address in ((robot, ROBOT_ADDRESS), (learner, LEARNER_ADDRESS)):
            veth = hosts.veth(ns)
            ip("link", "set", veth, "netns", ns)
            ip("-n", ns, "addr", "add", f"{address}/24", "dev", veth)
            ip("-n", ns, "link", "set", veth, "up")
            ip("-n", ns, "link", "set", "lo", "up")
    except BaseException:
        hosts.remove()
        raise
    return hosts
