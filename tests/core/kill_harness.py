"""Kill ``sslrl train`` with SIGKILL at random moments and resume it each time (test_checkpoint_faults).

Usage: kill_harness.py DIR KILLS ARGV_JSON. Trains DIR/full without interruption, then DIR/killed with KILLS
kills, half of them at a random moment of the run and half inside a checkpoint write, resuming after each
kill (``--resume`` when a checkpoint exists, else a fresh start), then lets the last attempt finish.
Every attempt is a real process: forked from this one, which has imported torch, MuJoCo and the project
already, so an attempt starts in a fraction of a second instead of seconds. In the children, hashing a
checkpoint file sleeps 30 ms: that widens the write window so that kills can land inside it. Prints one JSON
line: {"kills": n, "in_write": m}.
"""

from __future__ import annotations

import json
import os
import random
import signal
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import dm_control.suite  # noqa: E402, F401  (imported before forking: the children start fast)
import torch  # noqa: E402

import sslrl_core.checkpoint as checkpoint  # noqa: E402
from sslrl.cli import main  # noqa: E402
from sslrl_core.checkpoint import CKPT_DIR, has_checkpoint  # noqa: E402

torch.set_num_threads(1)


def start(out: Path, argv: list[str]) -> int:
    """Fork one ``sslrl train`` attempt on ``out``; returns its pid."""
    args = ["train", *argv, "--out", str(out), *(["--resume"] if has_checkpoint(out) else [])]
    pid = os.fork()
    if pid == 0:  # the child: an ordinary sslrl train process
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            slow_hash = checkpoint._sha256

            def hash_slowly(path):
                time.sleep(0.03)
                return slow_hash(path)

            checkpoint._sha256 = hash_slowly
            code = main(args)
        except BaseException:  # noqa: BLE001 - report and exit: a child must never return into the harness
            import traceback

            traceback.print_exc()
            code = 1
        os._exit(code)
    return pid


def finish(out: Path, argv: list[str]) -> None:
    pid = start(out, argv)
    _, status = os.waitpid(pid, 0)
    if os.waitstatus_to_exitcode(status) != 0:
        raise SystemExit(f"training {out} failed with status {os.waitstatus_to_exitcode(status)}")


def in_write(out: Path) -> bool:
    root = out / CKPT_DIR
    return root.is_dir() and any(p.name.startswith(".tmp-") for p in root.iterdir())


def main_harness(base: Path, kills: int, argv: list[str]) -> dict:
    rng = random.Random(0)
    t0 = time.monotonic()
    finish(base / "full", argv)
    t_full = time.monotonic() - t0
    out = base / "killed"
    done = {"kills": 0, "in_write": 0}
    while done["kills"] < kills:
        pid = start(out, argv)
        inside = done["kills"] % 2 == 1
        deadline = time.monotonic() + (60 if inside else rng.uniform(0.05, 1.0))
        while time.monotonic() < deadline and not (inside and in_write(out)):
            if os.waitpid(pid, os.WNOHANG) != (0, 0):
                raise SystemExit("an attempt finished before it was killed: make the run longer")
            time.sleep(0.002)
        if inside:
            time.sleep(rng.uniform(0.0, 0.06))  # somewhere inside the (widened) write
            done["in_write"] += in_write(out)
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        done["kills"] += 1
    t_kills = time.monotonic() - t0 - t_full
    finish(out, argv)
    done.update(full_s=round(t_full, 1), kills_s=round(t_kills, 1), last_s=round(time.monotonic() - t0 - t_full
                                                                                 - t_kills, 1))
    return done


if __name__ == "__main__":
    report = main_harness(Path(sys.argv[1]), int(sys.argv[2]), json.loads(sys.argv[3]))
    print(json.dumps(report), flush=True)
