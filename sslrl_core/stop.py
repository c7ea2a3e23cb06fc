"""How a training process is asked to stop: Ctrl-C (SIGINT), SIGTERM (``timeout``, systemd, Docker, Slurm, Ray),
SIGHUP (a closed terminal) and SIGUSR1 (a grid's parent to its workers) all mean "stop cleanly".

While a workspace trains with ``graceful_stop`` the first such signal asks it to checkpoint at the end of the
current episode and stop (KeyboardInterrupt then); a second SIGINT, SIGTERM or SIGHUP stops at once, a repeated
SIGUSR1 changes nothing (a terminal's Ctrl-C reached the workers too). The request is the process's, so a grid
worker that was asked to stop starts no further run (``stop_requested``). Outside a training loop
``interrupt_on_signals`` makes SIGTERM and SIGHUP raise KeyboardInterrupt, as SIGINT does by default, so that one
path (the checkpoint, the resume hint) serves them all; the exit status is then 128 + the signal's number.
"""

from __future__ import annotations

import signal
import sys
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
"""The signals that mean "stop cleanly" (a second one: "stop now")."""


class Stopped(KeyboardInterrupt):
    """A stop signal outside a training loop; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


class _StopRequest:
    requested = False
    signum: int | None = None

    @classmethod
    def handler(cls, signum: int, frame: Any) -> None:
        if cls.requested:
            if signum in STOP_SIGNALS:  # a second Ctrl-C or SIGTERM: stop now
                raise Stopped(signum)
            return
        cls.requested = True
        cls.signum = signum
        name = "Ctrl-C" if signum == signal.SIGINT else signal.Signals(signum).name
        again = "" if signum == signal.SIGUSR1 else f" ({name} again to stop now)"
        print(f"{name}: checkpointing at the end of this episode, then stopping{again}", file=sys.stderr, flush=True)


def stop_requested() -> bool:
    return _StopRequest.requested


def stop_signal(exc: BaseException | None = None) -> int:
    """The signal that stopped this process: ``exc``'s (a Stopped), else the first stop request's, else SIGINT."""
    if isinstance(exc, Stopped):
        return exc.signum
    if _StopRequest.signum is not None and _StopRequest.signum != signal.SIGUSR1:
        return _StopRequest.signum
    return signal.SIGINT


def clear_stop_request() -> None:
    """Forget a stop request (the end of a command that ran in a process that goes on: a test, a notebook)."""
    _StopRequest.requested = False
    _StopRequest.signum = None


def install_stop_handler() -> dict[int, Any]:
    """Make every stop signal and SIGUSR1 a graceful stop request in this process (main thread only); returns
    the previous handlers, for ``restore_handlers``."""
    return {signum: signal.signal(signum, _StopRequest.handler) for signum in (*STOP_SIGNALS, signal.SIGUSR1)}


def restore_handlers(previous: dict[int, Any]) -> None:
    for signum, handler in previous.items():
        signal.signal(signum, handler if handler is not None else signal.SIG_DFL)


def _raise_stopped(signum: int, frame: Any) -> None:
    raise Stopped(signum)


def interrupt_on_signals() -> None:
    """SIGTERM and SIGHUP raise KeyboardInterrupt (a Stopped) in the main thread, like SIGINT (main thread only)."""
    for signum in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(signum, _raise_stopped)
