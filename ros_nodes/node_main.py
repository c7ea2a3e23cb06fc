"""One ``main`` for every node: rclpy without its own signal handlers, so that on Ctrl-C, SIGTERM or SIGHUP the
node's threads are stopped (pump off, arm stopped) before the context goes away, then a quiet exit.

A node also exits when its parent dies (a closed terminal, a dropped SSH session, a killed ``sslrl up``):
Linux delivers SIGTERM through ``prctl(PR_SET_PDEATHSIG)``, and a watch on the parent's pid covers the
systems (and the race at start-up) where that signal does not come.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from ros_nodes.params import refuse_unknown
from uarm.priority import raise_priority  # noqa: F401 - the nodes' and harnesses' name for it

_PR_SET_PDEATHSIG = 1
PARENT_POLL_S = 0.5


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def exit_with_parent(poll_s: float = PARENT_POLL_S) -> threading.Event:
    """Arrange for SIGTERM when the parent process dies; return an Event set when the watch saw it die.

    PR_SET_PDEATHSIG fires when the parent *thread* exits; the pid watch (re-parenting to init or a
    subreaper changes ``getppid()``) catches everything else, including a parent that died before the prctl."""
    parent = os.getppid()
    orphaned = threading.Event()
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError):
            pass  # the watch below still works

    def watch() -> None:
        while not orphaned.wait(poll_s):
            if os.getppid() != parent:
                orphaned.set()
                os.kill(os.getpid(), signal.SIGTERM)
                return

    if parent != 1:  # started by init already: nothing to watch
        threading.Thread(target=watch, name="parent-watch", daemon=True).start()
    return orphaned


def run_node(node_factory, args: list[str] | None = None, threads: int = 1, nice: int | None = None) -> int:
    """Build the node, spin it (``threads`` > 1: a MultiThreadedExecutor), shut it down in the right order.
    ``nice``: a hardware driver asks for a larger CPU share (before rclpy starts its DDS threads, which inherit
    it), so a busy learner on the same machine delays its stops less."""
    if nice is not None:
        raise_priority(nice)
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    for signum in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
        signal.signal(signum, _raise_interrupt)
    exit_with_parent()
    node = None
    code = 0
    try:
        node = node_factory()
        refuse_unknown(node)
        executor = MultiThreadedExecutor(num_threads=threads) if threads > 1 else SingleThreadedExecutor()
        executor.add_node(node)
        try:
            # Spin in short slices: without rclpy's signal handlers, a blocking spin() would only notice
            # Ctrl-C at the next callback, and an idle node might have none.
            # A node's ``between_spins`` runs here, in the one thread that builds the executor's wait sets, and
            # never while one is being built: the only safe place to create or destroy entities while spinning
            # (a destroy from another thread can pull a waitable out of a wait set under construction).
            between_spins = getattr(node, "between_spins", None)
            while True:
                executor.spin_once(timeout_sec=0.1)
                if between_spins is not None:
                    between_spins()
        finally:
            executor.shutdown(timeout_sec=1.0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:  # invalid parameters: refuse to start, say why
        print(f"error: {exc}", file=sys.stderr, flush=True)
        code = 2
    finally:
        # A second signal during the shutdown must not cut it short: the driver's last act is pump off.
        for signum in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT):
            signal.signal(signum, signal.SIG_IGN)
        if node is not None:
            shutdown = getattr(node, "shutdown", None)
            if shutdown is not None:
                shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
