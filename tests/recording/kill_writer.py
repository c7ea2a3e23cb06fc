"""Child process of the SIGKILL test: records synthetic episodes until it is killed.

Usage: python -m tests.recording.kill_writer BAG. Prints ``episode N`` once episode N's chunk is on disk.
"""

from __future__ import annotations

import sys
from pathlib import Path

from sslrl.recording.recorder import BagRecorder
from tests.recording.helpers import synthetic_events

SEED, OBS_SHAPE, FRAME_STACK, ACTION_DIM, LENGTH = 7, (9, 16, 16), 3, 2, 10


def main(path: str) -> None:
    recorder = BagRecorder(Path(path), OBS_SHAPE, FRAME_STACK, ACTION_DIM, split_size_mb=0.05,
                           extra_topics={"state": "/sslrl/state"})
    episodes = 0
    for kind, payload in synthetic_events(SEED, OBS_SHAPE, FRAME_STACK, ACTION_DIM, [LENGTH] * 100_000,
                                          ["truncated"] * 100_000):
        if kind == "reset":
            recorder.on_reset(*payload)
        else:
            recorder.on_step(*payload)
            if payload[4]:
                episodes += 1
                print(f"episode {episodes}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1])
