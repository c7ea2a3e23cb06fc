"""``sslrl target tune``: propose the cube's HSV thresholds from a snapshot and a pixel box around the cube.

Inside the box, the cube's pixels are the saturated ones (the table and shadows around it are grey); their
hue is taken on the circle (red wraps around 0), the bounds are the 1st-99th percentiles widened by a margin,
saturation and value get a low floor only (light changes scale V, see ``calibration.target``). The proposal
is checked on the same image: how much of the box it marks, and how many pixels outside the box it marks.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from calibration.target import OPENCV_HUE_MAX, HsvRange, TargetDetector, TargetDetectorConfig


@dataclass(frozen=True)
class HsvProposal:
    hsv: HsvRange
    box_fraction: float  # of the box's pixels, marked by the proposal
    outside_pixels: int  # marked pixels outside the box (false positives on this image)
    detected_centroid_px: tuple[float, float] | None

    def yaml(self, node: str = "target") -> str:
        h, s, v = self.hsv.hue, self.hsv.saturation, self.hsv.value
        return (
            f"{node}:\n  hsv_hue: [{h[0]}, {h[1]}]\n  hsv_saturation: [{s[0]}, {s[1]}]\n"
            f"  hsv_value: [{v[0]}, {v[1]}]\n"
        )


def propose_hsv(
    image_rgb: np.ndarray, box: tuple[int, int, int, int], hue_margin: int = 4, min_saturation: int = 60
) -> HsvProposal:
    """HSV bounds for the saturated pixels inside box (x, y, width, height) of an RGB image."""
    x, y, w, h = (int(v) for v in box)
    height, width = image_rgb.shape[:2]
    if w <= 0 or h <= 0 or x < 0 or y < 0 or x + w > width or y + h > height:
        raise ValueError(f"box {box} is not inside the {width}x{height} image")
    hsv = cv2.cvtColor(image_rgb, cv2.COLOR_RGB2HSV)
    patch = hsv[y : y + h, x : x + w].reshape(-1, 3).astype(float)
    cube = patch[patch[:, 1] >= min_saturation]
    if len(cube) < 10:
        raise ValueError(
            f"only {len(cube)} pixels in the box have saturation >= {min_saturation}: is the cube in the box?"
        )
    angles = cube[:, 0] / OPENCV_HUE_MAX * 2 * np.pi
    centre = np.arctan2(np.sin(angles).mean(), np.cos(angles).mean())
    offsets = (np.angle(np.exp(1j * (angles - centre)))) / (2 * np.pi) * OPENCV_HUE_MAX
    low_off, high_off = np.percentile(offsets, [1, 99])
    centre_h = centre / (2 * np.pi) * OPENCV_HUE_MAX
    hue_low = int(np.floor(centre_h + low_off - hue_margin)) % OPENCV_HUE_MAX
    hue_high = int(np.ceil(centre_h + high_off + hue_margin)) % OPENCV_HUE_MAX
    sat_low = int(max(min_saturation, np.percentile(cube[:, 1], 2) * 0.8))
    val_low = int(max(30, np.percentile(cube[:, 2], 2) * 0.6))
    hsv_range = HsvRange(hue=(hue_low, hue_high), saturation=(sat_low, 255), value=(val_low, 255))
    detector = TargetDetector(TargetDetectorConfig(hsv=hsv_range))
    mask = detector.mask(image_rgb) > 0
    inside = np.zeros_like(mask)
    inside[y : y + h, x : x + w] = True
    detection = detector.detect(image_rgb)
    return HsvProposal(
        hsv=hsv_range,
        box_fraction=float(mask[inside].mean()),
        outside_pixels=int(mask[~inside].sum()),
        detected_centroid_px=None if not detection.found else tuple(float(c) for c in detection.centroid_px),
    )


def _box(text: str) -> tuple[int, int, int, int]:
    try:
        values = tuple(int(v) for v in text.split(","))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--box wants X,Y,WIDTH,HEIGHT in pixels, got {text!r}") from exc
    if len(values) != 4:
        raise argparse.ArgumentTypeError(f"--box wants four integers X,Y,WIDTH,HEIGHT, got {text!r}")
    return values  # type: ignore[return-value]


def tune_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sslrl target tune",
        description="Propose the target node's HSV thresholds from a snapshot (`sslrl snapshot`) and a box "
        "around the cube; prints the YAML to paste into the stack's parameters.",
    )
    parser.add_argument("--image", type=Path, required=True, help="snapshot PNG of the target camera")
    parser.add_argument("--box", type=_box, required=True, help="X,Y,WIDTH,HEIGHT around the cube, pixels")
    parser.add_argument("--hue-margin", type=int, default=4, help="widen the hue bounds by this (OpenCV units)")
    return parser


def tune_main(argv: list[str] | None = None) -> int:
    args = tune_parser().parse_args(argv)
    bgr = cv2.imread(str(args.image), cv2.IMREAD_COLOR)
    if bgr is None:
        print(f"--image {args.image}: not a readable image", file=sys.stderr)
        return 2
    try:
        proposal = propose_hsv(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), args.box, args.hue_margin)
    except ValueError as exc:
        print(f"--box: {exc}", file=sys.stderr)
        return 2
    print(f"# marks {proposal.box_fraction:.0%} of the box and {proposal.outside_pixels} pixels outside it; "
          f"cube found at {proposal.detected_centroid_px}", file=sys.stderr)
    print(proposal.yaml(), end="")
    return 0
