"""``sslrl up twin|robot``: every node of a stack as its own process, with its YAML parameters and the Fast DDS
profile for large images. Output is prefixed with the node's name and kept in ``<log_dir>/<node>.log``.
Ctrl-C stops everything cleanly; a critical node that dies stops the stack with a non-zero exit naming it; when the
stack's main node (the learner) finishes, the others are stopped and its exit code is returned. A stack stops
through the learner's checkpoint: the learner is asked first (SIGINT) and waited for, while the robot still runs.

Two hosts (``--role``): the robot host runs every node but the learner, serves the only /estop and /resume and
answers the learner's clock probes; the learner host runs the learner alone. ``--network lan|wifi`` gives both
the profile of a link (``NETWORK_PROFILES``) and the other host as a static peer, through the nodes' environment.

A node marked ``critical: false`` (the view: anything that only watches) is supervised like systemd's
``Restart=on-failure``: its death is logged and it is started again after a backoff, and the other nodes never
notice; one that exits with code 2 (an expected failure: a taken port, a bad parameter) is not restarted, and the
stack runs on without it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config" / "ros"
FASTDDS_PROFILE = CONFIG / "fastdds_localhost.xml"
STOP_GRACE_S = 10.0
MAIN_STOP_GRACE_S = 120.0
"""How long a main node (the learner) may take to stop: the step in flight, then its checkpoint (replay buffer
included) is written."""
RESTART_DELAYS_S = (0.5, 1.0, 2.0, 5.0, 10.0, 30.0)  # a non-critical node's backoff, after each death in a row
STABLE_S = 60.0  # a non-critical node that ran this long starts its backoff over


@dataclass
class NodeSpec:
    name: str
    module: str
    main: bool = False
    parameters: dict = field(default_factory=dict)
    critical: bool = True  # False: its death is logged and it is restarted; the stack runs on


def known_stacks() -> list[str]:
    """The stacks of config/ros/ (``sslrl up NAME``)."""
    return sorted(p.stem for p in CONFIG.glob("*.yaml") if not p.stem.startswith("safety"))


def load_stack(name_or_path: str, overrides: dict[str, dict] | None = None,
               only: list[str] | None = None) -> list[NodeSpec]:
    path = Path(name_or_path)
    if not path.suffix:
        path = CONFIG / f"{name_or_path}.yaml"
    if not path.is_file():
        known = ", ".join(known_stacks())
        raise ValueError(f"unknown stack {name_or_path!r}; known stacks: {known} (or a YAML path)")
    doc = yaml.safe_load(path.read_text()) or {}
    params = doc.get("parameters", {}) or {}
    specs = []
    for node_name, entry in (doc.get("nodes") or {}).items():
        if not isinstance(entry, dict) or "module" not in entry:
            raise ValueError(f"{path}: node {node_name!r} needs a module")
        merged = dict(params.get(node_name, {}) or {})
        merged.update((overrides or {}).get(node_name, {}))
        specs.append(NodeSpec(node_name, entry["module"], bool(entry.get("main", False)), merged,
                              critical=bool(entry.get("critical", True))))
    unknown = set(overrides or {}) - {s.name for s in specs}
    if unknown:
        raise ValueError(f"--set names unknown node(s) {sorted(unknown)}; stack nodes: {[s.name for s in specs]}")
    if only:
        missing = set(only) - {s.name for s in specs}
        if missing:
            raise ValueError(f"--only names unknown node(s) {sorted(missing)}")
        specs = [s for s in specs if s.name in only]
    return specs


ROLES = ("all", "robot", "learner")
"""``sslrl up --role``: all (one host), robot (the hardware side: every node but the learner, and the only /estop
and /resume), learner (the learner alone, against a robot host's stack: no /estop or /resume of its own)."""
NETWORK_PROFILES = {"lan": CONFIG / "fastdds_lan.xml", "wifi": CONFIG / "fastdds_wifi.xml"}
"""``sslrl up --network``: the Fast DDS profile of a stack split over a link (UDPv4 only, 4 MB socket buffers,
lease duration); the default, for one host, is FASTDDS_PROFILE (shared memory, loopback only)."""
LEARNER_CLOCK_PROBE_S = 10.0
"""How long a learner on its own host (``--role learner``) probes the robot host's clock at start."""


def role_specs(specs: list[NodeSpec], role: str) -> list[NodeSpec]:
    """The nodes of ``role``: robot keeps every node but the main one (the learner), learner only the main one."""
    if role not in ROLES:
        raise ValueError(f"--role {role!r}: expected one of {', '.join(ROLES)}")
    if role == "all":
        return specs
    kept = [s for s in specs if s.main == (role == "learner")]
    if not kept:
        raise ValueError(f"--role {role}: the stack has no {'learner' if role == 'learner' else 'robot'} node")
    return kept


SPLITS = ("remote-only", "remote-local")
"""How the learning is split between the hosts: remote-only, the learner node (acting and updating) on the learner
host; remote-local, an actor on the robot host with a copy of the policy and the updates on the learner host."""


def split_specs(specs: list[NodeSpec], role: str, split: str = "remote-only") -> list[NodeSpec]:
    """The nodes of ``role`` (``role_specs``) for ``split``. remote-local turns the stack's learner into an actor
    on the robot side (``ros_nodes.actor_node``) and a remote learner on the learner side
    (``ros_nodes.remote_learner_node``), both with the learner's parameters; one host (role all) runs both, and
    whichever finishes first ends the stack."""
    if split not in SPLITS:
        raise ValueError(f"--split {split!r}: expected one of {', '.join(SPLITS)}")
    if split == "remote-only":
        return role_specs(specs, role)
    learners = [s for s in role_specs(specs, "learner")]
    if len(learners) != 1:
        raise ValueError(f"--split remote-local needs exactly one learner node, the stack has {len(learners)}")
    learner = learners[0]
    actor = NodeSpec("actor", "ros_nodes.actor_node", main=True, parameters=dict(learner.parameters))
    remote = NodeSpec(learner.name, "ros_nodes.remote_learner_node", main=True, parameters=dict(learner.parameters))
    if role == "learner":
        return [remote]
    robot = role_specs(specs, "robot")
    return robot + [actor] if role == "robot" else robot + [actor, remote]


def network_environment(network: str, peers: list[str]) -> dict[str, str]:
    """The environment of a stack split over a link: the network's Fast DDS profile, discovery on the subnet and
    the other host(s) as static peers (unicast discovery: multicast often does not cross a Wi-Fi access point or
    a routed link)."""
    if network not in NETWORK_PROFILES:
        raise ValueError(f"--network {network!r}: expected one of {', '.join(NETWORK_PROFILES)}")
    env = {"FASTRTPS_DEFAULT_PROFILES_FILE": str(NETWORK_PROFILES[network]), "ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    if peers:
        env["ROS_STATIC_PEERS"] = ";".join(peers)
    return env


def stack_environment(base: dict[str, str] | None = None, network: dict[str, str] | None = None) -> dict[str, str]:
    """The nodes' environment: ``base`` (this process's) with the stack's defaults, and ``network`` (from
    ``network_environment``) over everything: a split stack must not keep a loopback-only profile."""
    env = dict(os.environ if base is None else base)
    env.update(network or {})
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(FASTDDS_PROFILE))
    env.setdefault("MUJOCO_GL", "egl")
    env["PYTHONUNBUFFERED"] = "1"
    return env


class EmergencyStop:
    """Serves ESTOP and RESUME from the launcher process. ``trigger()`` (the ``s`` key, ESTOP) calls the arm's
    latched ARM_ESTOP and the learner's pause at once; ``resume()`` (RESUME, ``sslrl resume``) releases both.
    Two nodes in their own context, each with a single-threaded executor in its own thread: the services' node
    waits in its callback while the clients' node receives the answers (a multi-threaded executor costs tens
    of milliseconds per call, ros2_on_pip.md 2.6)."""

    def __init__(self, network: dict[str, str] | None = None) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.signals import SignalHandlerOptions

        from ros_nodes import contract
        from ros_nodes.clock_offset import serve_clock

        os.environ.update({k: v for k, v in stack_environment(network=network).items()
                           if k.startswith(("ROS_", "FASTRTPS"))})
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("sslrl_estop", context=self.context)
        self.client_node = rclpy.create_node("sslrl_estop_clients", context=self.context)
        self.estop_client = self.client_node.create_client(contract.ARM_ESTOP.type, contract.ARM_ESTOP.name)
        self.release_client = self.client_node.create_client(contract.ARM_RELEASE.type, contract.ARM_RELEASE.name)
        self.pause_client = self.client_node.create_client(contract.LEARNER_PAUSE.type, contract.LEARNER_PAUSE.name)
        self.node.create_service(contract.ESTOP.type, contract.ESTOP.name, self._on_estop)
        self.node.create_service(contract.RESUME.type, contract.RESUME.name, self._on_resume)
        serve_clock(self.client_node)  # for a learner on another host; this node's callbacks never wait
        self.executors = []
        self._threads = []
        for node in (self.node, self.client_node):
            executor = SingleThreadedExecutor(context=self.context)
            executor.add_node(node)
            thread = threading.Thread(target=executor.spin, name=f"{node.get_name()}-executor", daemon=True)
            thread.start()
            self.executors.append(executor)
            self._threads.append(thread)

    def _call_both(self, arm_client, arm_request, learner_request, attempts: int, attempt_timeout_s: float,
                   discovery_s: float) -> tuple[object, object]:
        """Both calls go out together. Both requests are idempotent, so an unanswered one is sent again (a reply
        can be lost while a client's discovery completes). The arm's service is waited for (``discovery_s``):
        right after start-up the launcher may not have discovered it yet, and a stop must not be skipped."""
        if not arm_client.service_is_ready():
            arm_client.wait_for_service(timeout_sec=discovery_s)
        wanted = {what: (client, request) for what, client, request in (
            ("arm", arm_client, arm_request), ("learner", self.pause_client, learner_request))
            if client.service_is_ready()}
        replies: dict[str, object] = {}
        for _ in range(attempts):
            calls = {}
            for what, (client, request) in wanted.items():
                if what not in replies:
                    done = threading.Event()
                    future = client.call_async(request)
                    future.add_done_callback(lambda _f, d=done: d.set())
                    calls[what] = (future, done)
            deadline = time.monotonic() + attempt_timeout_s
            for what, (future, done) in calls.items():
                if done.wait(max(0.0, deadline - time.monotonic())):
                    replies[what] = future.result()
            if len(replies) == len(wanted):
                break
        return replies.get("arm"), replies.get("learner")

    def trigger(self, attempts: int = 4, attempt_timeout_s: float = 0.5) -> tuple[bool, str]:
        """Latched stop of the arm and pause of the learner; success means the arm's driver took the stop."""
        from std_srvs.srv import SetBool, Trigger

        from ros_nodes import contract

        arm, learner = self._call_both(self.estop_client, Trigger.Request(), SetBool.Request(data=True), attempts,
                                       attempt_timeout_s, discovery_s=2.0)
        parts = [f"arm: {arm.message}" if arm else f"arm: NOT STOPPED ({contract.ARM_ESTOP.name} did not answer)",
                 f"learner: {learner.message}" if learner else "learner: not running (nothing to pause)"]
        return bool(arm and arm.success), "; ".join(parts)

    def resume(self, attempts: int = 4, attempt_timeout_s: float = 0.5) -> tuple[bool, str]:
        from std_srvs.srv import SetBool, Trigger

        from ros_nodes import contract

        arm, learner = self._call_both(self.release_client, Trigger.Request(), SetBool.Request(data=False),
                                       attempts, attempt_timeout_s, discovery_s=2.0)
        parts = [f"arm: {arm.message}" if arm else f"arm: {contract.ARM_RELEASE.name} did not answer",
                 f"learner: {learner.message}" if learner else "learner: not running"]
        return bool(arm and arm.success), "; ".join(parts)

    def _on_estop(self, request, response):
        response.success, response.message = self.trigger()
        print(f"sslrl up: EMERGENCY STOP: {response.message}", file=sys.stderr, flush=True)
        return response

    def _on_resume(self, request, response):
        response.success, response.message = self.resume()
        print(f"sslrl up: resume: {response.message}", file=sys.stderr, flush=True)
        return response

    def watch_keyboard(self) -> None:
        """``s`` + Enter on the launcher's terminal triggers the stop, ``r`` + Enter resumes (stdin a terminal)."""
        if not sys.stdin.isatty():
            return

        def read() -> None:
            for line in sys.stdin:
                key = line.strip().lower()
                if key == "s":
                    ok, message = self.trigger()
                    print(f"sslrl up: EMERGENCY STOP {'engaged' if ok else 'FAILED'}: {message} (release it: r + "
                          "Enter here, or `sslrl resume`)", file=sys.stderr, flush=True)
                elif key == "r":
                    ok, message = self.resume()
                    print(f"sslrl up: resume {'done' if ok else 'FAILED'}: {message}", file=sys.stderr, flush=True)

        threading.Thread(target=read, name="estop-keyboard", daemon=True).start()
        print("sslrl up: press s + Enter for an emergency stop (arm stopped and latched, pump off, learner paused); "
              "r + Enter releases it", file=sys.stderr)

    def close(self) -> None:
        import rclpy

        for executor in self.executors:
            executor.shutdown(timeout_sec=1.0)
        for thread in self._threads:
            thread.join(timeout=2.0)
        self.node.destroy_node()
        self.client_node.destroy_node()
        rclpy.try_shutdown(context=self.context)


class _Interrupted(KeyboardInterrupt):
    """SIGTERM / SIGHUP / SIGINT reached the launcher; ``signum`` is forwarded to every node."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class Stack:
    def __init__(self, specs: list[NodeSpec], log_dir: Path | None = None, echo: bool = True,
                 estop: bool = True, network: dict[str, str] | None = None) -> None:
        self.specs = specs
        self.estop = estop  # serve /estop (and the s key) from this process while the stack runs
        self.network = network or {}  # network_environment(): a stack split over a link
        self.log_dir = Path(log_dir or tempfile.mkdtemp(prefix="sslrl-stack-"))
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.echo = echo
        self.processes: dict[str, subprocess.Popen] = {}
        self._threads: list[threading.Thread] = []
        self._started_at: dict[str, float] = {}
        self._deaths: dict[str, int] = {}           # non-critical node -> deaths in a row
        self._restart_at: dict[str, float] = {}     # non-critical node -> when it starts again
        self.restarts: dict[str, int] = {}          # non-critical node -> how often it was restarted
        self.params_file = self.log_dir / "parameters.yaml"
        self.params_file.write_text(yaml.safe_dump(
            {f"/{s.name}": {"ros__parameters": s.parameters} for s in specs if s.parameters}, sort_keys=False))

    def command(self, spec: NodeSpec) -> list[str]:
        return [sys.executable, "-m", spec.module, "--ros-args", "-r", f"__node:={spec.name}",
                "--params-file", str(self.params_file)]

    def start(self, spec: NodeSpec) -> subprocess.Popen:
        again = spec.name in self._started_at  # a restart appends to the node's log
        log = open(self.log_dir / f"{spec.name}.log", "a" if again else "w")  # noqa: SIM115 - closed by the pump
        if again:
            log.write(f"--- sslrl up: {spec.name} restarted ---\n")
            log.flush()
        self._started_at[spec.name] = time.monotonic()
        proc = subprocess.Popen(self.command(spec), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                env=stack_environment(network=self.network), cwd=ROOT, text=True, bufsize=1)
        self.processes[spec.name] = proc
        thread = threading.Thread(target=self._pump, args=(spec.name, proc, log), daemon=True)
        thread.start()
        self._threads.append(thread)
        return proc

    def _pump(self, name: str, proc: subprocess.Popen, log) -> None:
        with log:
            for line in proc.stdout:
                log.write(line)
                log.flush()
                if self.echo:
                    sys.stdout.write(f"[{name}] {line}")
                    sys.stdout.flush()

    def stop(self, signum: int = signal.SIGINT) -> None:
        """Send ``signum`` to every node (each shuts down cleanly: pump off, arm stopped), wait, then SIGKILL
        stragglers. The main nodes (the learner) go first and the others keep serving them meanwhile: the learner
        cuts its episode after the step in flight and checkpoints. Nodes also exit by themselves if this process
        dies first (ros_nodes.node_main). A non-critical node due to restart is not started again."""
        self._restart_at.clear()
        mains = {s.name for s in self.specs if s.main}
        first = [p for name, p in self.processes.items() if name in mains]
        names = {proc: name for name, proc in self.processes.items()}
        self._signal_and_wait(first, signum, MAIN_STOP_GRACE_S, names)
        self._signal_and_wait(list(self.processes.values()), signum, STOP_GRACE_S, names)
        for thread in self._threads:
            thread.join(timeout=2.0)

    def _signal_and_wait(self, procs: list[subprocess.Popen], signum: int, grace_s: float,
                         names: dict[subprocess.Popen, str]) -> None:
        for proc in procs:
            if proc.poll() is None:
                proc.send_signal(signum)
        deadline = time.monotonic() + grace_s
        for proc in procs:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                # Said, never silent: a learner killed here loses the work since its last checkpoint.
                name = names.get(proc, str(proc.pid))
                print(f"sslrl up: {name} did not stop within {grace_s:g} s of {signal.Signals(signum).name}: "
                      f"killed (SIGKILL); its log: {self.log_dir / f'{name}.log'}", file=sys.stderr, flush=True)
                proc.kill()
                proc.wait()

    def run(self, before_main=None) -> int:
        """Start the support nodes, then (after ``before_main``) the main node; supervise until done.
        SIGTERM, SIGHUP and SIGINT are forwarded to every node, and the launcher waits for them to exit."""
        mains = [s for s in self.specs if s.main]
        forwarded = signal.SIGTERM  # the stack ends by itself (a node died, the learner finished): SIGTERM, which
        # also ends quietly a node still starting (SIGINT would be a KeyboardInterrupt traceback in its imports)

        def on_signal(signum, frame):
            raise _Interrupted(signum)

        previous = {signum: signal.signal(signum, on_signal) for signum in (signal.SIGTERM, signal.SIGHUP)}
        estop = None
        try:
            estop = EmergencyStop(self.network) if self.estop else None
            if estop is not None:
                estop.watch_keyboard()
            for spec in self.specs:
                if not spec.main:
                    self.start(spec)
            if before_main is not None:
                before_main()
            for spec in mains:
                self.start(spec)
            return self._supervise({s.name for s in mains})
        except KeyboardInterrupt as exc:
            forwarded = getattr(exc, "signum", signal.SIGINT)
            print(f"sslrl up: {signal.Signals(forwarded).name}: stopping the stack", file=sys.stderr)
            return 128 + forwarded
        finally:
            # A second signal must not cut the shutdown short (nodes switch the pump off as they exit).
            for signum in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
                signal.signal(signum, signal.SIG_IGN)
            try:
                self.stop(forwarded)
                if estop is not None:
                    estop.close()
            finally:
                for signum, handler in previous.items():
                    signal.signal(signum, handler)
                signal.signal(signal.SIGINT, signal.default_int_handler)

    def _supervise(self, mains: set[str]) -> int:
        specs = {s.name: s for s in self.specs}
        while True:
            for name, proc in list(self.processes.items()):
                code = proc.poll()
                if code is None or name in self._restart_at:
                    continue
                if name in mains and code == 0:
                    print(f"sslrl up: {name} finished; stopping the stack", file=sys.stderr)
                    return 0
                if not specs[name].critical:
                    self._watcher_exited(specs[name], code)
                    continue
                what = "refused its input (exit code 2)" if code == 2 else f"died with exit code {code}"
                print(f"sslrl up: node {name!r} {what}; stopping the stack through the learner's checkpoint "
                      f"(log: {self.log_dir / (name + '.log')})", file=sys.stderr)
                return 2 if code == 2 else 1  # a refused parameter or device is an input error, as the node's
            now = time.monotonic()
            for name, due in list(self._restart_at.items()):
                if now >= due:
                    del self._restart_at[name]
                    self.restarts[name] = self.restarts.get(name, 0) + 1
                    self.start(specs[name])
            time.sleep(0.1)

    def _watcher_exited(self, spec: NodeSpec, code: int) -> None:
        """A non-critical node ended: restart it after its backoff, or (exit code 2, an expected failure that a
        restart would repeat) let the stack run on without it. The other nodes are not told."""
        log = self.log_dir / f"{spec.name}.log"
        if code == 2:
            self.processes.pop(spec.name)
            lines = [line for line in log.read_text().splitlines() if line.strip()] if log.exists() else []
            reason = lines[-1].strip() if lines else "no output"
            print(f"sslrl up: node {spec.name!r} cannot run ({reason}); the stack runs on without it "
                  f"(log: {log})", file=sys.stderr)
            return
        if time.monotonic() - self._started_at[spec.name] >= STABLE_S:
            self._deaths[spec.name] = 0
        deaths = self._deaths.get(spec.name, 0)
        delay = RESTART_DELAYS_S[min(deaths, len(RESTART_DELAYS_S) - 1)]
        self._deaths[spec.name] = deaths + 1
        self._restart_at[spec.name] = time.monotonic() + delay
        print(f"sslrl up: node {spec.name!r} (not critical) died with exit code {code}; restarting it in "
              f"{delay:g} s, the stack runs on (log: {log})", file=sys.stderr)


def call_trigger(service: str, timeout_s: float, network: dict[str, str] | None = None) -> tuple[bool, str]:
    """Call a std_srvs/Trigger service from this process (the launcher's --calibrate)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from std_srvs.srv import Trigger

    from ros_nodes.service_call import ServiceTimeout, ServiceUnavailable, call_service

    os.environ.update({k: v for k, v in stack_environment(network=network).items()
                       if k.startswith(("ROS_", "FASTRTPS"))})
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("sslrl_up", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    spinner = threading.Thread(target=executor.spin, name="sslrl-up-call", daemon=True)
    spinner.start()
    try:
        client = node.create_client(Trigger, service)
        try:
            response = call_service(client, Trigger.Request(), timeout_s, wait_s=30.0)
        except ServiceUnavailable:
            return False, f"{service} did not appear in 30 s"
        except ServiceTimeout:
            return False, f"{service} did not answer in {timeout_s} s"
        return response.success, response.message
    finally:
        executor.shutdown(timeout_sec=1.0)
        spinner.join(timeout=2.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
