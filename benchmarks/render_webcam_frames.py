"""The twin's frames through its three looks, for the README: clean render, basic realism, webcam profile.

    MUJOCO_GL=egl .venv/bin/python benchmarks/render_webcam_frames.py [--out docs/twin_webcam_profile.png]

One PNG: rows top and front camera, columns clean / realistic (basic) / realistic (webcam), seed 0, the arm
holding the tag over the workspace beside the cube; each frame is the 640x480 render shown at half size.
"""

from __future__ import annotations

import argparse

import cv2
import numpy as np

import sim_twin
from sim_twin.realism import RealismConfig

LOOKS = (("clean render", None), ("realistic (basic)", RealismConfig()), ("webcam profile", RealismConfig.webcam()))


def frames(seed: int = 0) -> list[list[np.ndarray]]:
    rows: list[list[np.ndarray]] = [[], []]
    for _label, realism in LOOKS:
        twin = sim_twin.UArmTwin(sim_twin.TwinConfig(fast_render=True, realism=realism), seed=seed)
        twin.move_to((200.0, 60.0, 80.0))
        twin.run_for(0.5)
        for row, camera in enumerate(("top", "front")):
            for _ in range(6):  # the webcam's auto-exposure settles over a few frames, as a live stream's
                frame = twin.render(camera)
            rows[row].append(frame)
        twin.close()
    return rows


def compose(rows: list[list[np.ndarray]]) -> np.ndarray:
    tiles = []
    for row in rows:
        small = [cv2.resize(f, (320, 240), interpolation=cv2.INTER_AREA) for f in row]
        tiles.append(np.hstack(small))
    image = np.vstack(tiles).copy()
    for column, (label, _realism) in enumerate(LOOKS):
        cv2.putText(image, label, (8 + 320 * column, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (255, 255, 0), 2)
    return image


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="docs/twin_webcam_profile.png")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    cv2.imwrite(args.out, cv2.cvtColor(compose(frames(args.seed)), cv2.COLOR_RGB2BGR))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
