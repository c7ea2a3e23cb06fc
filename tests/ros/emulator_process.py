"""The uArm serial emulator in its own process, controlled over stdin, so that a test's probe (whose timings are
measured) shares no interpreter with the emulated arm's physics.

Protocol, one line each way: ``lose`` (every reply from now on is lost) / ``clean`` (no faults) / ``power off``
/ ``power on`` (the 12 V supply goes away or comes back, `@5`) / ``vanish SECONDS`` (the port disappears, its pty
closed, and comes back as a new device after that long) -> ``ok``;
``pump`` -> the emulated pump status (0 off, 1 on, 2 holding); ``quit``. The first line out is ``ready``.
Run: ``python -m tests.ros.emulator_process LINK``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import threading
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def main(argv: list[str]) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    from sim_twin.serial_emulator import UArmSerialEmulator
    from sim_twin.serial_faults import FaultConfig, FaultInjector

    emulator = UArmSerialEmulator(dialect=argv[1] if len(argv) > 1 else "4.x", seed=1, boot_delay_s=0.1,
                                  link=argv[0]).start()
    print("ready", flush=True)
    try:
        for line in sys.stdin:
            command = line.strip()
            if command == "lose":
                emulator.faults = FaultInjector(FaultConfig(no_reply_rate=1.0), seed=0)
            elif command == "clean":
                emulator.faults = FaultInjector(FaultConfig(), seed=0)
            elif command in ("power off", "power on"):
                emulator.inject_power(command == "power on")
            elif command.startswith("vanish "):
                emulator.inject_port_vanish(float(command.split()[1]))
            elif command == "pump":
                print(int(emulator.twin.pump_status()), flush=True)
                continue
            elif command == "quit":
                break
            print("ok", flush=True)
    finally:
        emulator.stop()
    return 0


class EmulatorProcess:
    """The test side: start, toggle faults, read the pump, stop."""

    def __init__(self, link: Path, dialect: str = "4.x") -> None:
        self.link = link
        self._lock = threading.Lock()
        env = dict(os.environ, PYTHONPATH=str(ROOT))
        self.proc = subprocess.Popen([sys.executable, "-m", "tests.ros.emulator_process", str(link), dialect],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, cwd=ROOT, env=env)
        first = self.proc.stdout.readline().strip()
        if first != "ready":
            self.proc.kill()
            raise RuntimeError(f"the emulator process did not start (said {first!r})")

    def _ask(self, command: str) -> str:
        with self._lock:
            self.proc.stdin.write(command + "\n")
            self.proc.stdin.flush()
            return self.proc.stdout.readline().strip()

    def lose_replies(self) -> None:
        assert self._ask("lose") == "ok"

    def clean(self) -> None:
        assert self._ask("clean") == "ok"

    def power(self, on: bool) -> None:
        assert self._ask(f"power {'on' if on else 'off'}") == "ok"

    def vanish(self, seconds: float) -> None:
        assert self._ask(f"vanish {seconds}") == "ok"

    def pump_status(self) -> int:
        return int(self._ask("pump"))

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write("quit\n")
                self.proc.stdin.flush()
                self.proc.wait(timeout=10)
            except (OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
