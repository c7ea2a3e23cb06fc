"""Where runs execute: in this process, on a local process pool (the default), or on Ray.

Every backend offers the same two verbs: ``submit(fn, *args) -> job id`` and ``next_done() -> (job id,
result or the exception it raised)``. ``fn`` must be a module-level function and its arguments picklable,
because the pool and Ray ship them to other processes. Ray is optional: it is imported only by RayBackend.
"""

from __future__ import annotations

import abc
import itertools
import multiprocessing
import os
import signal
import sys
import time
from collections import deque
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

BACKENDS = ("local", "ray")


class Backend(abc.ABC):
    """A pool of workers; use as a context manager so workers are released on errors and Ctrl-C."""

    name = "backend"

    @abc.abstractmethod
    def submit(self, fn: Callable[..., Any], *args: Any) -> int:
        """Queue ``fn(*args)``; returns a job id."""

    @abc.abstractmethod
    def next_done(self) -> tuple[int, Any]:
        """Block until a job finishes; its result, or the exception it raised (not re-raised)."""

    @abc.abstractmethod
    def pending(self) -> int:
        """Jobs submitted and not yet returned by next_done."""

    def close(self, wait: bool = True) -> None:  # noqa: B027 - optional hook: the inline backend holds nothing
        """Release the workers; ``wait=False`` (on an error) does not wait for running jobs."""

    def interrupt(self) -> None:
        """Ctrl-C: start nothing new, let running trainings checkpoint and stop, release the workers."""
        self.close(wait=False)

    def __enter__(self) -> Backend:
        return self

    def __exit__(self, exc_type: object, *exc: object) -> None:
        if isinstance(exc_type, type) and issubclass(exc_type, KeyboardInterrupt):
            self.interrupt()
        else:
            self.close(wait=exc_type is None)


class InlineBackend(Backend):
    """Runs jobs one at a time in this process, when asked for the next result (``--workers 0``: debugging)."""

    name = "inline"

    def __init__(self) -> None:
        self._queue: deque[tuple[int, Callable[..., Any], tuple[Any, ...]]] = deque()
        self._ids = itertools.count()

    def submit(self, fn: Callable[..., Any], *args: Any) -> int:
        job = next(self._ids)
        self._queue.append((job, fn, args))
        return job

    def next_done(self) -> tuple[int, Any]:
        job, fn, args = self._queue.popleft()
        try:
            return job, fn(*args)
        except Exception as exc:  # a failed run is reported and retried by the grid, like on the other backends
            return job, exc

    def pending(self) -> int:
        return len(self._queue)


class LocalBackend(Backend):
    """A ``spawn`` process pool: fresh interpreters (no forked torch/OpenGL state), one run per worker."""

    name = "local"

    def __init__(self, workers: int | None = None) -> None:
        self.workers = workers or os.cpu_count() or 1
        self._executor = self._new_executor()
        self._jobs: dict[Future, int] = {}
        self._ids = itertools.count()

    def _new_executor(self) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                                   initializer=_worker_init)

    def submit(self, fn: Callable[..., Any], *args: Any) -> int:
        job = next(self._ids)
        try:
            future = self._executor.submit(fn, *args)
        except BrokenProcessPool:  # a worker died (OOM, segfault): its jobs failed; start a new pool for retries
            self._executor.shutdown(wait=False, cancel_futures=True)
            self._executor = self._new_executor()
            future = self._executor.submit(fn, *args)
        self._jobs[future] = job
        return job

    def next_done(self) -> tuple[int, Any]:
        done, _ = wait(self._jobs, return_when=FIRST_COMPLETED)
        future = min(done, key=self._jobs.__getitem__)  # oldest first: deterministic order when several finish
        job = self._jobs.pop(future)
        exc = future.exception()
        return job, exc if exc is not None else future.result()

    def pending(self) -> int:
        return len(self._jobs)

    def close(self, wait: bool = True) -> None:
        # Running jobs that outlive an error finish on their own; the run lock keeps a second
        # invocation from working on the same run meanwhile.
        self._executor.shutdown(wait=wait, cancel_futures=True)

    def interrupt(self) -> None:
        """Ctrl-C: ask every worker to stop (SIGUSR1, which never escalates: a terminal's Ctrl-C reached them too,
        and a second signal must not turn it into "stop now"): each running training checkpoints at the end of its
        episode and stops, queued runs are refused. A second Ctrl-C reaches the workers from the terminal and
        stops them at once; here it waits 10 s for them, then kills what is left (checkpoints are atomic)."""
        workers = [p for p in getattr(self._executor, "_processes", {}).values() if p.is_alive()]
        self._executor.shutdown(wait=False, cancel_futures=True)
        _signal(workers, signal.SIGUSR1)
        if workers:
            print(f"stopping: {len(workers)} worker(s) checkpoint their runs at the end of the current episode "
                  "(Ctrl-C again to stop now)", file=sys.stderr, flush=True)
        try:
            for worker in workers:
                worker.join()
        except KeyboardInterrupt:
            deadline = time.monotonic() + 10
            for worker in workers:
                worker.join(timeout=max(0.0, deadline - time.monotonic()))
                if worker.is_alive():
                    worker.kill()


def _worker_init() -> None:
    """Pool workers take SIGINT (a terminal's Ctrl-C) and SIGUSR1 (the parent's) as a graceful stop request."""
    from sslrl_core.workspace import install_stop_handler

    install_stop_handler()


def _signal(workers: list[Any], signum: int) -> None:
    for worker in workers:
        try:
            os.kill(worker.pid, signum)
        except (ProcessLookupError, TypeError):
            pass


def _localhost_only() -> None:
    """Make a Ray instance that this process starts listen on 127.0.0.1 only.

    Ray otherwise binds its GCS, raylet and workers to the machine's outward IP. Its loopback mode is
    switched by this variable, read when ray is imported; children (raylet, workers) inherit it.
    """
    os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    os.environ["RAY_USAGE_STATS_ENABLED"] = "0"  # no usage reports leave the machine
    if "ray" in sys.modules:  # imported before us: set the constant the variable would have set
        from ray._private import ray_constants

        ray_constants.ENABLE_RAY_CLUSTER = False


class RayBackend(Backend):
    """Ray tasks. ``address=None`` starts a local instance on this machine (localhost only, ``num_cpus``
    CPUs); ``"auto"``, ``"HOST:PORT"`` or ``"ray://HOST:PORT"`` connect to an existing cluster, whose nodes
    must have this project installed and see the output directory (a shared filesystem)."""

    name = "ray"

    def __init__(self, address: str | None = None, num_cpus: int | None = None, cpus_per_run: float = 1.0,
                 gpus_per_run: float = 0.0) -> None:
        if address in (None, "", "local"):
            _localhost_only()
        try:
            import ray
        except ImportError as exc:
            raise ValueError("the Ray backend needs ray: pip install 'sslrl[ray]' (or use --backend local)") from exc
        self._ray = ray
        env_vars = {k: os.environ[k] for k in ("MUJOCO_GL", "PYOPENGL_PLATFORM") if k in os.environ}
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                  "runtime_env": {"env_vars": env_vars}}
        if address in (None, "", "local"):
            ray.init(address="local", num_cpus=num_cpus or os.cpu_count() or 1, **kwargs)
        else:
            ray.init(address=address, **kwargs)
        self._options = {"num_cpus": cpus_per_run, "num_gpus": gpus_per_run,
                         "max_retries": 0}  # retries belong to the grid, which also counts them
        self._remote: dict[Callable[..., Any], Any] = {}
        self._jobs: dict[Any, int] = {}
        self._ids = itertools.count()

    def submit(self, fn: Callable[..., Any], *args: Any) -> int:
        if fn not in self._remote:
            self._remote[fn] = self._ray.remote(fn).options(**self._options)
        job = next(self._ids)
        self._jobs[self._remote[fn].remote(*args)] = job
        return job

    def next_done(self) -> tuple[int, Any]:
        ready, _ = self._ray.wait(list(self._jobs), num_returns=1)
        ref = ready[0]
        job = self._jobs.pop(ref)
        try:
            return job, self._ray.get(ref)
        except Exception as exc:  # RayTaskError (wrapping the run's error), WorkerCrashedError, ...
            return job, exc

    def pending(self) -> int:
        return len(self._jobs)

    def close(self, wait: bool = True) -> None:
        for ref in self._jobs:
            self._ray.cancel(ref, force=True)
        self._jobs.clear()
        self._ray.shutdown()


def make_backend(name: str, workers: int | None = None, address: str | None = None,
                 gpus_per_run: float = 0.0) -> Backend:
    """``local`` with ``workers=0`` runs in this process; ``ray`` starts or joins a Ray cluster."""
    if name == "local":
        if address:
            raise ValueError("--address only applies to --backend ray")
        return InlineBackend() if workers == 0 else LocalBackend(workers)
    if name == "ray":
        return RayBackend(address, num_cpus=workers or None, gpus_per_run=gpus_per_run)
    raise ValueError(f"unknown backend {name!r}; known: {', '.join(BACKENDS)}")
