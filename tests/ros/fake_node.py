"""A stand-in for a stack node in the launcher's tests: no ROS, its behaviour read from the stack's parameter file
(``record``: a file it appends its events to; ``exit_after_s`` and ``exit_code``: end by itself; ``stop_s``: how long
its clean stop takes, as a learner writing its checkpoint)."""

from __future__ import annotations

import os
import signal
import sys
import time

import yaml


def main() -> None:
    argv = sys.argv
    name = argv[argv.index("-r") + 1].split(":=", 1)[1]
    with open(argv[argv.index("--params-file") + 1]) as f:
        params = yaml.safe_load(f)[f"/{name}"]["ros__parameters"]

    def record(event: str) -> None:
        with open(params["record"], "a") as f:
            f.write(f"{name} {event} {time.monotonic():.3f}\n")

    def stop(signum, frame) -> None:
        record(signal.Signals(signum).name)
        time.sleep(params.get("stop_s", 0.0))
        record("exited")
        sys.exit(0)

    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    record(f"started {os.getpid()}")
    if "exit_after_s" in params:
        time.sleep(params["exit_after_s"])
        if params.get("exit_code", 0) == 2:
            print("error: port 8765 is taken", flush=True)
        record("exited")
        sys.exit(params.get("exit_code", 0))
    while True:
        time.sleep(0.05)


if __name__ == "__main__":
    main()
