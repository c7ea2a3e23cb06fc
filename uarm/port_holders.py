"""Which processes hold a device open: read from /proc (Linux), for a message that names the program to stop."""

from __future__ import annotations

import os


def port_holders(path: str, limit: int = 3) -> list[str]:
    """``["pid 1234 (python3 -m serial.tools.miniterm ...)"]`` for the processes, other than this one, with
    ``path`` open; empty where /proc is absent or their file descriptors are not readable to this user."""
    try:
        device = os.path.realpath(path)
        pids = [name for name in os.listdir("/proc") if name.isdigit() and int(name) != os.getpid()]
    except OSError:
        return []
    holders = []
    for pid in pids:
        try:
            fds = os.listdir(f"/proc/{pid}/fd")
            holds = any(os.readlink(f"/proc/{pid}/fd/{fd}") == device for fd in fds)
        except OSError:
            continue  # gone, or another user's process
        if not holds:
            continue
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as file:
                command = " ".join(file.read().replace(b"\0", b" ").decode(errors="replace").split())
        except OSError:
            command = "?"
        holders.append(f"pid {pid} ({command[:80] or '?'})")
        if len(holders) >= limit:
            break
    return holders
