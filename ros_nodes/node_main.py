"""One ``main`` for every node: rclpy without its own signal handlers, so that on Ctrl-C or SIGTERM the node's
threads are stopped (pump off, arm stopped) before the context goes away, then a quiet exit."""

from __future__ import annotations

import signal
import sys

import rclpy
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt


def run_node(node_factory, args: list[str] | None = None, threads: int = 1) -> int:
    """Build the node, spin it (``threads`` > 1: a MultiThreadedExecutor), shut it down in the right order."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGTERM, _raise_interrupt)
    node = None
    code = 0
    try:
        node = node_factory()
        executor = MultiThreadedExecutor(num_threads=threads) if threads > 1 else SingleThreadedExecutor()
        executor.add_node(node)
        try:
            # Spin in short slices: without rclpy's signal handlers, a blocking spin() would only notice
            # Ctrl-C at the next callback, and an idle node might have none.
            while True:
                executor.spin_once(timeout_sec=0.1)
        finally:
            executor.shutdown(timeout_sec=1.0)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:  # invalid parameters: refuse to start, say why
        print(f"error: {exc}", file=sys.stderr, flush=True)
        code = 2
    finally:
        if node is not None:
            shutdown = getattr(node, "shutdown", None)
            if shutdown is not None:
                shutdown()
            node.destroy_node()
        rclpy.try_shutdown()
    return code
