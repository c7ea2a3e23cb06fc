"""A larger CPU share for the threads that must not wait for a core: the stop path and the driver."""

from __future__ import annotations

import os
import threading


def raise_priority(nice: int) -> bool:
    """Lower the calling thread's nice value (threads it starts inherit it) where permitted (root or
    CAP_SYS_NICE); False, and nothing changed, otherwise."""
    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), nice)
        return True
    except (OSError, AttributeError):
        return False
