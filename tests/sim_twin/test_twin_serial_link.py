"""``sslrl twin-serial --link``: the symlink goes away on every exit (Ctrl-C, SIGTERM, a closed terminal)."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_the_link_is_removed_on_exit(tmp_path, sig):
    link = tmp_path / "ttyUARM"
    proc = subprocess.Popen([sys.executable, "-m", "sslrl", "twin-serial", "--link", str(link)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        device = proc.stdout.readline().strip()  # the emulator prints its pty once it serves it
        assert device.startswith("/dev/"), proc.stderr.read() if proc.poll() is not None else device
        deadline = time.monotonic() + 30
        while not link.is_symlink():
            assert time.monotonic() < deadline
            time.sleep(0.02)
        assert str(link.readlink()) == device
        proc.send_signal(sig)
        assert proc.wait(timeout=30) == 0
    finally:
        proc.kill()
    assert not link.is_symlink() and not link.exists()
