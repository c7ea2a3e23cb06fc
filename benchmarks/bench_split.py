"""The stack split over a link (issue 28): the robot side and the learner side of the twin stack in two network
namespaces joined by a veth pair, for each split mode, link and viewing stream; prints one row per run, a closing
summary, and a JSON summary with --out.

Each run makes fresh namespaces (tests/ros/netns.py: robot 10.228.0.1, learner 10.228.0.2), shapes the link,
starts ``sslrl up twin --role robot`` in one and ``sslrl up twin --robot-host 10.228.0.1`` in the other (both with
``--network`` of the link and ``--split MODE``), and two probes (benchmarks/split_probe.py): one in the robot
namespace (what was published, and its local latency) and one in the learner namespace (what crossed). Once the
learner steps, the probes count the frames stamped in a window of --seconds:

- frames delivered: the learner's small frames ``/<camera>/image_small`` and the viewer's frames (with JPEG the
  compressed topics ``/<camera>/image_raw/compressed``, without it the raw ``/<camera>/image_raw``, which is what
  a Foxglove view on the learner host would otherwise pull across the link), received in the learner namespace /
  published (seen in the robot namespace), matched by header stamp. In remote-local the actor takes the small
  frames on the robot host: they are counted there ("N local") and not probed on the learner host, where a
  subscriber would pull them across; what crosses is /split (the status's link meter, rx/tx_bytes_per_s);
- frame latency p50 / p95: header stamp to receipt in the learner namespace (one kernel, one clock), beside the
  same in the robot namespace (the twin's render and publish, no link);
- the learner's step p95: ``step_p95_s`` of /learner/status (each step's duration, action sent to observation
  assembled, over the run so far; in remote-local the actor's), its last publication after the window; and the
  control period p95 in the window, from the arrival of the moves (/uarm/move) at the probe beside the node that
  sends them (the learner's, or the robot's in remote-local; step_period_s is 0.1 s);
- bytes per second each way: the robot-side veth's tx_bytes (robot -> learner) and rx_bytes (learner -> robot)
  over the window (kernel counters read with ``ip netns exec``), beside the tbf queue's drops. The learner probe's
  own copy of the small frames crosses too (a second subscriber: ``probe_small_bytes_per_s``).

Links (both veth ends, each direction):
- wired: ``tc qdisc add dev VETH root tbf rate 1gbit burst 256kb latency 10ms``, no loss, Fast DDS profile lan;
- wifi: ``tbf rate 50mbit burst 64kb latency 50ms`` and 0.5 % random loss at each end's ingress, profile wifi.
The loss is a packet filter in tc itself, a classic BPF program on the clsact ingress hook (``tc filter add dev
VETH ingress bpf da bytecode ...``: load a random number, drop the packet with TC_ACT_SHOT below the threshold):
netem is missing from some kernels (this machine's too), and this machine has neither iptables nor nft (their
kernel parts are there, their commands are not); cls_bpf and tbf are in every distribution kernel.

The learner is cheap: random actions only (seed steps cover the whole run: no update, the link is under test, not
the learning), 100-step episodes on a 0.1 s control period, batch 8, hidden 32, a 2000-transition replay; the
twin in fast physics (``twin.real_time=false``; the renders stay at their rates: raw 5 Hz, small 10 Hz, no raw
frame mid-move) with the learner's frames at --small-size (100: the preset's). Needs root (namespaces and tc):
without, one line and exit 2. A mode whose ``sslrl up`` refuses ``--split MODE`` (exit 2 on either side) is one
"not available" row with its error line.

Usage: python benchmarks/bench_split.py [--modes remote-only,remote-local] [--links wired,wifi] [--jpeg on,off]
       [--seconds 45] [--small-size 100] [--out split.json]
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
os.environ.setdefault("MUJOCO_GL", "egl")

from ros_nodes import contract  # noqa: E402
from ros_nodes.launcher import network_environment, stack_environment  # noqa: E402
from tests.ros.helpers import stack_env  # noqa: E402
from tests.ros.netns import (  # noqa: E402
    LEARNER_ADDRESS,
    ROBOT_ADDRESS,
    NamespacesUnavailable,
    TwoHosts,
    in_namespace,
    make_two_hosts,
)

MODES = ("remote-only", "remote-local")


@dataclass(frozen=True)
class Link:
    network: str
    """sslrl up --network (the Fast DDS profile)."""
    rate: str
    burst: str
    latency: str
    """tbf: the rate, the bucket, and how long a packet may wait in its queue before it is dropped."""
    loss: float
    """Random loss at each end's ingress (a fraction)."""


LINKS = {"wired": Link("lan", "1gbit", "256kb", "10ms", 0.0),
         "wifi": Link("wifi", "50mbit", "64kb", "50ms", 0.005)}

TC_ACT_OK, TC_ACT_SHOT = 0, 2
SKF_AD_RANDOM = (1 << 32) - 0x1000 + 56  # the ancillary load of a random u32 in classic BPF (SKF_AD_OFF + 56)


class LinkUnavailable(RuntimeError):
    """tc cannot shape the veth here."""


def random_drop_bytecode(loss: float) -> str:
    """Classic BPF for ``tc filter ... bpf da bytecode``: drop a packet with probability ``loss``."""
    threshold = int(round(loss * (1 << 32)))
    program = [(0x20, 0, 0, SKF_AD_RANDOM),  # ld rand
               (0x35, 1, 0, threshold),  # jge threshold: skip the drop
               (0x06, 0, 0, TC_ACT_SHOT),  # ret: drop
               (0x06, 0, 0, TC_ACT_OK)]  # ret: pass
    return ",".join([str(len(program))] + [" ".join(map(str, op)) for op in program])


def _tc(ns: str, *args: str) -> str:
    done = subprocess.run(in_namespace(ns, "tc", *args), capture_output=True, text=True, timeout=10)
    if done.returncode != 0:
        raise LinkUnavailable(f"tc {' '.join(args[:5])} ... in a namespace: {done.stderr.strip() or done.stdout}")
    return done.stdout


def shape_link(hosts: TwoHosts, link: Link) -> None:
    for ns in (hosts.robot, hosts.learner):
        veth = hosts.veth(ns)
        _tc(ns, "qdisc", "add", "dev", veth, "root", "tbf", "rate", link.rate, "burst", link.burst, "latency",
            link.latency)
        if link.loss > 0:
            _tc(ns, "qdisc", "add", "dev", veth, "clsact")
            _tc(ns, "filter", "add", "dev", veth, "ingress", "bpf", "da", "bytecode", random_drop_bytecode(link.loss))


def tbf_dropped(hosts: TwoHosts, ns: str) -> int:
    text = _tc(ns, "-s", "qdisc", "show", "dev", hosts.veth(ns))
    match = re.search(r"qdisc tbf .*?\n\s*Sent \d+ bytes \d+ pkt \(dropped (\d+)", text)
    return int(match.group(1)) if match else 0


def small_topics() -> list[str]:
    return [contract.image_small(c).name for c in contract.CAMERAS]


def viewer_topics(jpeg: bool) -> list[str]:
    return [contract.image_raw(c).name + ("/compressed" if jpeg else "") for c in contract.CAMERAS]


# ------------------------------------------------------------------------------------ processes
class Probe:
    """split_probe.py in a namespace; its JSON lines are read in a thread."""

    def __init__(self, ns: str, name: str, topics: list[str], env: dict[str, str], status: bool = False,
                 moves: bool = False) -> None:
        cmd = [sys.executable, str(ROOT / "benchmarks" / "split_probe.py"), "--name", name, "--topics",
               ",".join(topics)] + (["--status"] if status else []) + (["--moves"] if moves else [])
        self.proc = subprocess.Popen(in_namespace(ns, *cmd), stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.STDOUT, text=True, env=env, cwd=ROOT)
        self.statuses: list[dict] = []
        self.results: queue.Queue = queue.Queue()
        self.other: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        for line in self.proc.stdout:
            try:
                obj = json.loads(line)
            except json.JSONDecodeError:
                self.other.append(line.rstrip())
                continue
            if "status" in obj:
                self.statuses.append(obj)
            elif "result" in obj:
                self.results.put(obj["result"])

    def window(self, t0_ns: int, t1_ns: int) -> None:
        self.proc.stdin.write(f"window {t0_ns} {t1_ns}\n")
        self.proc.stdin.flush()

    def result(self, timeout_s: float) -> dict:
        try:
            return self.results.get(timeout=timeout_s)
        except queue.Empty:
            raise RuntimeError(f"probe gave no result in {timeout_s:.0f} s: {self.other[-5:]}") from None

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.close()  # an end of input without a window: the probe leaves
            except OSError:
                pass
            try:
                self.proc.wait(timeout=15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def start_side(ns: str, args: list[str], log: Path) -> subprocess.Popen:
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as out:
        return subprocess.Popen(in_namespace(ns, sys.executable, "-m", "sslrl", "up", "twin", *args), stdout=out,
                                stderr=subprocess.STDOUT, env=stack_env(), cwd=ROOT)


def stop_side(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()  # SIGTERM: the launcher stops its nodes
    try:
        proc.wait(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


def last_line(log: Path) -> str:
    lines = [line.strip() for line in log.read_text(errors="replace").splitlines() if line.strip()]
    return lines[-1] if lines else "(no output)"


# ------------------------------------------------------------------------------------ one run
def twin_sets(small_size: int) -> list[str]:
    return ["--set", "twin.real_time=false", "--set", f"twin.small_size={small_size}"]


def learner_sets(run_dir: Path | None, small_size: int, updates: bool = False) -> list[str]:
    """The learner's settings; without ``run_dir`` the robot side's (remote-local's actor reads the same names).
    ``updates``: the preset's own networks and batch, learning after 50 seed steps (remote-only: one update per
    step, inside it; remote-local: beside the actor); else random actions only, no update."""
    values = {"out": run_dir, "steps": 10**6, "seed_steps": 10**6, "batch_size": 8, "hidden_dim": 32,
              "replay_capacity": 2000, "episode_steps": 100, "eval_every": 0, "eval_episodes": 1,
              "checkpoint_every": 10**6, "image_size": small_size, "crop_size": small_size * 84 // 100,
              "step_period_s": 0.1, "step_timeout_s": 3, "fault_backoff_s": 0.5}
    if updates:
        values.update(seed_steps=50, batch_size=None, hidden_dim=None, step_timeout_s=10)
    return [a for k, v in values.items() if v is not None for a in ("--set", f"learner.{k}={v}")]


def _percentile_ms(values: list[float], q: float) -> float | None:
    return round(float(np.percentile(values, q)), 1) if values else None


def stream_figures(topics: list[str], robot: dict, learner: dict, seconds: float) -> dict:
    """Delivered / published and latencies of ``topics``, both cameras together and per topic."""
    per_topic, published, delivered, lat, local = {}, 0, 0, [], []
    for topic in topics:
        sent = {f[0] for f in robot[topic]["frames"]}
        got = {f[0]: f for f in learner[topic]["frames"]}
        crossed = [got[s] for s in sent & got.keys()]
        latencies = [(f[1] - f[0]) / 1e6 for f in crossed]
        local_lat = [(f[1] - f[0]) / 1e6 for f in robot[topic]["frames"]]
        per_topic[topic] = {"published": len(sent), "delivered": len(crossed),
                            "publishers": robot[topic]["publishers"],
                            "latency_p50_ms": _percentile_ms(latencies, 50),
                            "latency_p95_ms": _percentile_ms(latencies, 95),
                            "bytes_per_frame": int(np.mean([f[2] for f in crossed])) if crossed else None}
        published += len(sent)
        delivered += len(crossed)
        lat += latencies
        local += local_lat
    return {"published": published, "delivered": delivered,
            "delivered_fraction": round(delivered / published, 4) if published else None,
            "published_hz": round(published / seconds, 2), "latency_p50_ms": _percentile_ms(lat, 50),
            "latency_p95_ms": _percentile_ms(lat, 95), "robot_side_latency_p50_ms": _percentile_ms(local, 50),
            "robot_side_latency_p95_ms": _percentile_ms(local, 95), "topics": per_topic}


def move_periods(moves_ns: list[int]) -> dict:
    """The learner's control period in the window, from its moves' arrival in its own namespace; the intervals
    across a reset (over 5x the median) are left out and counted."""
    periods = np.diff(np.sort(np.asarray(moves_ns, dtype=np.int64))) / 1e9
    if len(periods) == 0:
        return {"moves": len(moves_ns), "period_p50_s": None, "period_p95_s": None, "across_resets": 0}
    inside = periods[periods <= 5 * np.median(periods)]
    return {"moves": len(moves_ns), "period_p50_s": round(float(np.percentile(inside, 50)), 4),
            "period_p95_s": round(float(np.percentile(inside, 95)), 4),
            "across_resets": int(len(periods) - len(inside))}


def missing_viewer_line(topics: list[str], robot: dict, jpeg: bool) -> str | None:
    for topic in topics:
        if not robot[topic]["frames"]:
            if robot[topic]["publishers"] == 0:
                what = "no JPEG topic" if jpeg else "no raw frames"
                return f"no frames on {topic}: the robot side publishes {what}"
            return f"no frames on {topic} in the window ({robot[topic]['publishers']} publishers)"
    return None


def run_one(mode: str, link_name: str, jpeg: bool, args: argparse.Namespace, tmp: Path, index: int) -> dict:
    link = LINKS[link_name]
    row: dict = {"mode": mode, "link": link_name, "jpeg": jpeg, "load_avg_start": os.getloadavg()[0]}
    where = tmp / f"{mode}-{link_name}-jpeg-{'on' if jpeg else 'off'}"
    row["log_dir"] = str(where)
    split = ["--split", mode]
    hosts = make_two_hosts(f"{os.getpid() % 10000}{index}")
    procs: list[subprocess.Popen] = []
    probes: list[Probe] = []
    try:
        shape_link(hosts, link)
        robot_env = stack_environment(stack_env(), network=network_environment(link.network, []))
        learner_env = stack_environment(stack_env(), network=network_environment(link.network, [ROBOT_ADDRESS]))
        # remote-local acts on the robot host: its frames and moves stay there, only /split crosses the link (a
        # probe of the small frames in the learner namespace would pull them across)
        acts_on_robot = mode == "remote-local"
        robot = start_side(hosts.robot, ["--role", "robot", "--network", link.network, "--quiet", "--log-dir",
                                         str(where / "robot"), *split, *twin_sets(args.small_size),
                                         *learner_sets(None, args.small_size, args.updates)], where / "robot.out")
        procs.append(robot)
        robot_probe = Probe(hosts.robot, "split_probe_robot", small_topics() + viewer_topics(jpeg), robot_env,
                            moves=acts_on_robot)
        probes.append(robot_probe)
        learner = start_side(hosts.learner, ["--robot-host", ROBOT_ADDRESS, "--network", link.network, "--quiet",
                                             "--log-dir", str(where / "learner"), *split,
                                             *learner_sets(where / "run", args.small_size, args.updates)],
                             where / "learner.out")
        procs.append(learner)
        learner_probe = Probe(hosts.learner, "split_probe_learner",
                              ([] if acts_on_robot else small_topics()) + viewer_topics(jpeg), learner_env,
                              status=True, moves=not acts_on_robot)
        probes.append(learner_probe)

        started = time.monotonic()
        while True:  # until the learner (remote-local: the actor) steps
            for side, proc in (("robot", robot), ("learner", learner)):
                if proc.poll() is not None:
                    line = last_line(where / f"{side}.out")
                    if proc.returncode == 2:
                        return {**row, "available": False, "reason": f"{side} side: {line}"}
                    return {**row, "available": True, "error": f"{side} side exited {proc.returncode}: {line}"}
            status = learner_probe.statuses[-1]["status"] if learner_probe.statuses else {}
            if status.get("state") == "running" and status.get("step_p50_s", "None") != "None":
                break  # a step timed: the learner steps (its env_step is the count at its last change of state)
            if time.monotonic() - started > args.start_timeout:
                return {**row, "available": True,
                        "error": f"the learner did not step in {args.start_timeout:.0f} s (status {status or 'none'})"}
            time.sleep(0.5)
        row["start_s"] = round(time.monotonic() - started, 1)
        print(f"bench_split: {mode} {link_name} jpeg {'on' if jpeg else 'off'}: steps began after "
              f"{row['start_s']} s; measuring {args.seconds:g} s after {args.warmup:g} s", file=sys.stderr,
              flush=True)

        t0 = time.time_ns() + int(args.warmup * 1e9)
        t1 = t0 + int(args.seconds * 1e9)
        for probe in probes:
            probe.window(t0, t1)
        sides = (("robot", hosts.robot), ("learner", hosts.learner))
        time.sleep(max(0.0, (t0 - time.time_ns()) / 1e9))
        rx0, tx0 = hosts.interface_bytes(hosts.robot)
        drops0 = {name: tbf_dropped(hosts, ns) for name, ns in sides}
        time.sleep(max(0.0, (t1 - time.time_ns()) / 1e9))
        rx1, tx1 = hosts.interface_bytes(hosts.robot)
        drops = {name: tbf_dropped(hosts, ns) - drops0[name] for name, ns in sides}
        robot_frames, learner_frames = robot_probe.result(60), learner_probe.result(60)
        status = learner_probe.statuses[-1]["status"] if learner_probe.statuses else {}
    finally:
        for probe in probes:
            probe.stop()
        for proc in reversed(procs):
            stop_side(proc)
        hosts.remove()

    seconds = args.seconds
    row["available"] = True
    row["small"] = stream_figures(small_topics(), robot_frames, robot_frames if acts_on_robot else learner_frames,
                                  seconds)
    row["small"]["consumer"] = "robot host" if acts_on_robot else "learner host"
    row["viewer"] = stream_figures(viewer_topics(jpeg), robot_frames, learner_frames, seconds)
    row["viewer_missing"] = missing_viewer_line(viewer_topics(jpeg), robot_frames, jpeg)
    small_bytes = 0 if acts_on_robot else sum(f[2] for t in small_topics() for f in learner_frames[t]["frames"])
    row["probe_small_bytes_per_s"] = round(small_bytes / seconds)
    row["robot_to_learner_bytes_per_s"] = round((tx1 - tx0) / seconds)
    row["learner_to_robot_bytes_per_s"] = round((rx1 - rx0) / seconds)
    row["tbf_dropped_packets"] = drops  # in the window, each side's queue towards the other
    row["moves"] = move_periods((robot_frames if acts_on_robot else learner_frames)["moves"])
    row["learner_status"] = status
    for key in ("step_p95_s", "step_p50_s", "late_steps", "env_step", "faults"):
        value = status.get(key)
        row[key] = None if value in (None, "None") else float(value)
    row["load_avg_end"] = os.getloadavg()[0]
    return row


# ------------------------------------------------------------------------------------ printing
HEADER = (f"{'mode':<13}{'link':<6}{'jpeg':<5}{'small frames':>14}{'p50/p95 ms':>13}{'viewer frames':>15}"
          f"{'p50/p95 ms':>13}{'step p95 s':>11}{'period p95':>11}{'r->l Mbit/s':>12}{'l->r Mbit/s':>12}")


def _frames(figures: dict) -> str:
    if figures.get("consumer") == "robot host":
        return f"{figures['published']} local"
    return f"{figures['delivered']}/{figures['published']}"


def _latency(figures: dict) -> str:
    p50, p95 = figures["latency_p50_ms"], figures["latency_p95_ms"]
    return "-" if p50 is None else f"{p50:.0f}/{p95:.0f}"


def format_row(row: dict) -> str:
    head = f"{row['mode']:<13}{row['link']:<6}{'on' if row['jpeg'] else 'off':<5}"
    if not row["available"]:
        return head + f"not available: {row['reason']}"
    if "error" in row:
        return head + f"failed: {row['error']} (logs in {row['log_dir']})"
    step = "-" if row["step_p95_s"] is None else f"{row['step_p95_s']:.3f}"
    period = "-" if row["moves"]["period_p95_s"] is None else f"{row['moves']['period_p95_s']:.3f}"
    line = (head + f"{_frames(row['small']):>14}{_latency(row['small']):>13}{_frames(row['viewer']):>15}"
            f"{_latency(row['viewer']):>13}{step:>11}{period:>11}{row['robot_to_learner_bytes_per_s'] * 8e-6:>12.2f}"
            f"{row['learner_to_robot_bytes_per_s'] * 8e-6:>12.2f}")
    return line + (f"\n{'':<24}{row['viewer_missing']}" if row["viewer_missing"] else "")


def summary_lines(rows: list[dict]) -> list[str]:
    lines = []
    done = [r for r in rows if r["available"] and "error" not in r]
    for r in done:
        small, viewer = r["small"], r["viewer"]
        what = "JPEG" if r["jpeg"] else "raw"
        seen = f"the viewer {viewer['delivered_fraction']:.1%} of the {what} frames" if viewer["published"] else \
            f"no {what} frames published for the viewer"
        if small["consumer"] == "robot host":
            frames = (f"the actor took its small frames on the robot host (p95 {small['latency_p95_ms']} ms), "
                      "none crossed")
            copy = ""
        else:
            frames = (f"the learner got {small['delivered_fraction'] or 0:.1%} of its small frames (p95 "
                      f"{small['latency_p95_ms']} ms, {small['robot_side_latency_p95_ms']} ms on the robot host)")
            copy = f" (the probe's copy of the small frames {r['probe_small_bytes_per_s'] / 1e6:.2f} of it)"
        meter = r["learner_status"]
        metered = f"; its status's link meter: {float(meter['tx_bytes_per_s']) / 1e3:.1f} kB/s out, " \
                  f"{float(meter['rx_bytes_per_s']) / 1e3:.1f} kB/s in" if "tx_bytes_per_s" in meter else ""
        lines.append(
            f"{r['mode']} over {r['link']}: {frames}, {seen}; step p95 {r['step_p95_s']} s, control period p95 "
            f"{r['moves']['period_p95_s']} s; {r['robot_to_learner_bytes_per_s'] / 1e6:.2f} MB/s robot -> learner"
            f"{copy}, {r['learner_to_robot_bytes_per_s'] / 1e6:.3f} MB/s back{metered}")
    refused = {}
    for r in rows:
        if not r["available"]:
            refused.setdefault((r["mode"], r["reason"]), []).append(f"{r['link']}/jpeg {'on' if r['jpeg'] else 'off'}")
        elif "error" in r:
            lines.append(f"{r['mode']} over {r['link']}, jpeg {'on' if r['jpeg'] else 'off'}: failed ({r['error']})")
    for (mode, reason), runs in refused.items():
        lines.append(f"{mode}: not available ({', '.join(runs)}): {reason}")
    return lines


def _choices(text: str, allowed, option: str) -> list[str]:
    values = [v.strip() for v in text.split(",") if v.strip()]
    wrong = [v for v in values if v not in allowed]
    if wrong or not values:
        raise SystemExit(f"bench_split: {option} {text!r}: expected a comma-separated list of {', '.join(allowed)}")
    return values


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", default=",".join(MODES), help="split modes (sslrl up --split), comma-separated")
    parser.add_argument("--links", default="wired,wifi", help="links: wired (1 Gbit), wifi (50 Mbit, 0.5 %% loss)")
    parser.add_argument("--jpeg", default="on,off", help="on: the viewer probe takes the JPEG topics; off: the raw")
    parser.add_argument("--seconds", type=float, default=45.0, help="the measured window of each run")
    parser.add_argument("--small-size", type=int, default=100, help="the learner's frames (twin.small_size)")
    parser.add_argument("--warmup", type=float, default=5.0, help="seconds from the learner's first step to the "
                                                                  "window")
    parser.add_argument("--start-timeout", type=float, default=300.0, help="seconds for the learner's first steps")
    parser.add_argument("--updates", action="store_true",
                        help="learn: the preset's networks and batch, updates after 50 seed steps (the mode's cost "
                             "on the control cycle); default: random actions, no update (the link alone)")
    parser.add_argument("--out", help="write the JSON summary here")
    args = parser.parse_args(argv)
    modes = _choices(args.modes, MODES, "--modes")
    links = _choices(args.links, tuple(LINKS), "--links")
    jpegs = [v == "on" for v in _choices(args.jpeg, ("on", "off"), "--jpeg")]

    if shutil.which("tc") is None:
        print("bench_split: no `tc` command (iproute2): the links cannot be shaped here", file=sys.stderr)
        return 2
    tmp = Path(tempfile.mkdtemp(prefix="bench-split-"))
    print(f"bench_split: logs in {tmp}; {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}",
          file=sys.stderr, flush=True)
    rows: list[dict] = []
    runs = [(m, ln, j) for m in modes for ln in links for j in jpegs]
    for index, (mode, link_name, jpeg) in enumerate(runs):
        print(f"bench_split: run {index + 1}/{len(runs)}: {mode}, {link_name}, jpeg {'on' if jpeg else 'off'}",
              file=sys.stderr, flush=True)
        try:
            row = run_one(mode, link_name, jpeg, args, tmp, index)
        except (NamespacesUnavailable, LinkUnavailable) as exc:
            print(f"bench_split: skipped: {exc}", file=sys.stderr)
            return 2
        rows.append(row)
        if len(rows) == 1:
            print(HEADER)
        print(format_row(row), flush=True)
    print("\nsummary (the machine's load average at each run's start: "
          f"{', '.join(str(round(r['load_avg_start'], 2)) for r in rows)}):")
    for line in summary_lines(rows):
        print(f"  {line}")
    if args.out:
        summary = {"links": {k: asdict(v) for k, v in LINKS.items()}, "seconds": args.seconds,
                   "small_size": args.small_size, "cpus": os.cpu_count(),
                   "addresses": {"robot": ROBOT_ADDRESS, "learner": LEARNER_ADDRESS}, "runs": rows}
        Path(args.out).write_text(json.dumps(summary, indent=1))
        print(f"bench_split: wrote {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
