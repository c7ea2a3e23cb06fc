"""``sslrl calibrate board`` (the printable ChArUco board) and ``sslrl calibrate intrinsics`` (collect views
with coverage feedback, fit, save ``<prefix>_<camera>_intrinsics.yaml``).

On the robot the views come straight from the camera device (stop its camera node first: a V4L2 device has
one reader); ``--twin`` renders board views through the realistic twin camera's lens instead.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from calibration.errors import CalibrationError
from calibration.interfaces import TwinFactory
from calibration.intrinsics import (
    BoardDetector,
    BoardView,
    CharucoSpec,
    Coverage,
    fit_intrinsics,
    intrinsics_path,
    save_intrinsics,
    write_board_png,
)


def _squares(text: str) -> tuple[int, int]:
    try:
        x, y = (int(v) for v in text.lower().split("x"))
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--squares wants COLUMNSxROWS such as 7x5, got {text!r}") from exc
    return x, y


def _board_args(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--squares", type=_squares, default=(7, 5), help="squares across x down (default 7x5)")
    parser.add_argument("--square-mm", type=float, default=30.0, help="side of a square as printed, mm")
    parser.add_argument("--marker-mm", type=float, default=22.0, help="side of a marker as printed, mm")
    parser.add_argument("--dictionary", default="DICT_5X5_100", help="ArUco dictionary")


def _spec(args: argparse.Namespace) -> CharucoSpec:
    return CharucoSpec(args.squares[0], args.squares[1], args.square_mm, args.marker_mm, args.dictionary)


def board_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sslrl calibrate board", description="Write the printable ChArUco board.")
    parser.add_argument("--out", type=Path, required=True, help="PNG file to write")
    parser.add_argument("--dpi", type=int, default=300, help="print resolution stored in the PNG")
    parser.add_argument("--margin-mm", type=float, default=10.0, help="white margin around the board")
    _board_args(parser)
    return parser


def board_main(argv: list[str] | None = None) -> int:
    args = board_parser().parse_args(argv)
    try:
        spec = _spec(args)
        path = write_board_png(spec, args.out, args.dpi, args.margin_mm)
    except ValueError as exc:
        print(f"sslrl calibrate board: {exc}", file=sys.stderr)
        return 2
    w, h = spec.size_mm
    print(f"wrote {path}: board {w:.0f} x {h:.0f} mm ({spec.squares_x} x {spec.squares_y} squares of "
          f"{spec.square_mm:g} mm, markers {spec.marker_mm:g} mm), page {w + 2 * args.margin_mm:.0f} x "
          f"{h + 2 * args.margin_mm:.0f} mm at {args.dpi} dpi")
    print("print it at 100% (no 'fit to page'), glue it flat on card, measure one square: if it is not "
          f"{spec.square_mm:g} mm, pass the measured size with --square-mm to `sslrl calibrate intrinsics`")
    return 0


def camera_identity(device: str) -> str:
    """A stable name for a V4L2 device: its /dev/v4l/by-id link (serial number), else by-path (USB port)."""
    path = Path(f"/dev/video{device}") if device.isdigit() else Path(device)
    if not path.exists():
        return ""
    target = path.resolve()
    for folder in ("/dev/v4l/by-id", "/dev/v4l/by-path"):
        for link in sorted(Path(folder).glob("*")) if Path(folder).is_dir() else []:
            if link.resolve() == target:
                return f"{Path(folder).name}/{link.name}"
    return ""


def _device_frames(device: str, width: int, height: int, timeout_s: float) -> Iterator[np.ndarray]:
    source = int(device) if device.isdigit() else device
    cap = cv2.VideoCapture(source, cv2.CAP_V4L2)
    if not cap.isOpened():
        raise CalibrationError(f"cannot open camera {device!r}: is its camera node still running (stop it), "
                               "is it plugged in, may you read it (video group)?")
    cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*"MJPG"))
    cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
    cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
    cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)
    deadline = time.monotonic() + timeout_s
    try:
        while time.monotonic() < deadline:
            ok, bgr = cap.read()
            if not ok:
                raise CalibrationError(f"camera {device!r} stopped delivering frames")
            if bgr.shape[:2] != (height, width):
                raise CalibrationError(f"camera {device!r} delivers {bgr.shape[1]}x{bgr.shape[0]}, not "
                                       f"{width}x{height}: pick a mode it offers (`v4l2-ctl --list-formats-ext`)")
            yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
    finally:
        cap.release()


def _twin_frames(
    camera: str, spec: CharucoSpec, width: int, height: int, seed: int, count: int, make_twin: TwinFactory
) -> Iterator[np.ndarray]:
    from calibration.simulated import random_board_poses, render_board_view

    twin = make_twin(True, True, seed)[0]  # the realistic twin: its lens is what the views go through
    lens = twin.camera_lens(camera, width, height)
    rng = np.random.default_rng(seed)
    ppm = 3.0
    board = spec.image(ppm)
    distance = (1.6 * spec.size_mm[0] * lens.camera_matrix[0, 0] / width,
                2.6 * spec.size_mm[0] * lens.camera_matrix[0, 0] / width)
    for rvec, tvec in random_board_poses(rng, count, spec.size_mm, distance, lens.camera_matrix, (width, height)):
        yield render_board_view(board, ppm, lens.camera_matrix, lens.dist_coeffs, rvec, tvec, (width, height), rng)


def _is_new_view(view: BoardView, accepted: list[BoardView], min_shift_px: float) -> bool:
    """A view counts when the board moved (centre or size) since every accepted view."""
    centre = view.image_points.mean(axis=0)
    spread = view.image_points.std(axis=0).sum()
    for old in accepted:
        moved = np.linalg.norm(centre - old.image_points.mean(axis=0))
        resized = abs(spread - old.image_points.std(axis=0).sum()) / max(spread, 1.0)
        if moved < min_shift_px and resized < 0.15:
            return False
    return True


WRONG_BOARD = "markers from the dictionary were seen but no board corners: check --squares and --dictionary"


@dataclass
class ViewTally:
    """What the collection saw, for the progress line and the diagnosis of a failed collection."""

    frames: int = 0
    board_frames: int = 0  # board corners found
    marker_frames: int = 0  # markers of the dictionary found but no board corners

    def diagnosis(self, dictionary: str) -> str:
        """Why no board view came in, in one line (empty when the board was seen)."""
        if self.board_frames:
            return ""
        if self.marker_frames:
            return f"{WRONG_BOARD} (markers in {self.marker_frames} of {self.frames} frames)"
        return (f"no marker of {dictionary} in {self.frames} frames: is the board in view, lit, and printed from "
                "this --dictionary?")


def collect_views(frames: Iterator[np.ndarray], detector: BoardDetector, image_size: tuple[int, int], views: int,
                  log=print, min_shift_px: float = 40.0, progress_every_s: float = 1.0, clock=time.monotonic,
                  tally: ViewTally | None = None) -> tuple[list[BoardView], Coverage]:
    """Accept distinct, sharp board views until ``views`` are in and every coverage cell is filled. Every
    ``progress_every_s`` (``clock``) one progress line: views so far, where the board is still missing, and a
    wrong board's diagnosis while no corner has been found; ``tally`` (if given) counts what was seen."""
    accepted: list[BoardView] = []
    coverage = Coverage(image_size)
    tally = tally if tally is not None else ViewTally()
    start = next_report = clock()
    for frame in frames:
        view = detector.detect(frame)
        tally.frames += 1
        tally.board_frames += view is not None
        tally.marker_frames += view is None and detector.last_markers > 0
        now = clock()
        if now >= next_report + progress_every_s:
            next_report = now
            missing = coverage.missing()
            where = f"; board still missing at {', '.join(missing)}" if missing else ""
            wrong = tally.diagnosis(detector.spec.dictionary)
            log(f"{now - start:.0f} s: {len(accepted)}/{views} views from {tally.frames} frames "
                f"(board in {tally.board_frames}){where}" + (f"; {wrong}" if wrong else ""))
        if view is None or not _is_new_view(view, accepted, min_shift_px):
            continue
        grey = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
        x0, y0 = np.maximum(view.image_points.min(axis=0).astype(int), 0)
        x1, y1 = view.image_points.max(axis=0).astype(int) + 1
        if cv2.Laplacian(grey[y0:y1, x0:x1], cv2.CV_64F).var() < 20.0:
            log("board blurred (hold it still): view skipped")
            continue
        accepted.append(view)
        coverage.add(view)
        hint = "" if coverage.complete else ": move the board towards the '.' cells, tilted"
        # past the asked-for count only coverage is missing: say so rather than "view 9/8"
        count = f"view {len(accepted)}/{views}" if len(accepted) <= views else f"extra view {len(accepted) - views}"
        log(f"{count}: {len(view.object_points)} corners, {coverage.render()}{hint}")
        if len(accepted) >= views and coverage.complete:
            break
    return accepted, coverage


def intrinsics_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sslrl calibrate intrinsics",
                                     description="Fit a camera's matrix and lens distortion from ChArUco views.")
    parser.add_argument("--camera", required=True, help="camera name (top, front)")
    source = parser.add_mutually_exclusive_group()
    source.add_argument("--device", help="V4L2 device index or path (default: /dev/cam_<camera> if present, else 0)")
    source.add_argument("--twin", action="store_true", help="rendered views through the realistic twin's lens")
    parser.add_argument("--views", type=int, default=20, help="views to collect")
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    parser.add_argument("--timeout", type=float, default=300.0, help="give up collecting after this many s")
    parser.add_argument("--out", type=Path, default=Path("config/calibration"), help="folder for the YAML file")
    parser.add_argument("--prefix", default=None, help="file name prefix (default: robot, or twin with --twin)")
    parser.add_argument("--fit-k3", action="store_true", help="also fit k3 (strong wide-angle lenses, many views)")
    parser.add_argument("--seed", type=int, default=0, help="--twin: board poses and noise")
    _board_args(parser)
    return parser


def intrinsics_main(argv: list[str] | None = None, make_twin: TwinFactory | None = None) -> int:
    """``make_twin``: the twin for ``--twin`` (``sim_twin.calibration_twin``, given by ``sslrl``)."""
    args = intrinsics_parser().parse_args(argv)
    try:
        spec = _spec(args)
    except ValueError as exc:
        print(f"sslrl calibrate intrinsics: {exc}", file=sys.stderr)
        return 2
    size = (args.width, args.height)
    prefix = args.prefix or ("twin" if args.twin else "robot")
    detector = BoardDetector(spec)
    try:
        if args.twin:
            if make_twin is None:
                print("sslrl calibrate intrinsics: --twin needs the twin: run it as `sslrl calibrate intrinsics "
                      "--twin`", file=sys.stderr)
                return 2
            frames = _twin_frames(args.camera, spec, *size, args.seed, 4 * args.views, make_twin)
            identity = "twin"
        else:
            device = args.device or (f"/dev/cam_{args.camera}" if Path(f"/dev/cam_{args.camera}").exists() else "0")
            frames, identity = _device_frames(device, *size, args.timeout), camera_identity(device)
            print(f"show the board to camera {args.camera} ({device}); views are taken when it moved and is sharp")
        tally = ViewTally()
        views, coverage = collect_views(frames, detector, size, args.views, tally=tally)
        if not views and tally.frames:
            raise CalibrationError(f"camera {args.camera}: no board view in {tally.frames} frames: "
                                   f"{tally.diagnosis(spec.dictionary)}")
        if not coverage.complete:
            print(f"warning: {coverage.render()}: the corners of the image are not covered, the distortion there "
                  "is extrapolated", file=sys.stderr)
        result = fit_intrinsics(views, size, args.camera, spec, fit_k3=args.fit_k3, camera_id=identity)
    except (CalibrationError, ValueError) as exc:
        print(f"sslrl calibrate intrinsics: {exc}", file=sys.stderr)
        return 1
    k, d = result.lens.camera_matrix, result.lens.dist_coeffs
    print(f"camera {args.camera}: RMS {result.rms_px:.3f} px over {result.views_used} views "
          f"({result.views_rejected} rejected); fx {k[0, 0]:.1f} fy {k[1, 1]:.1f} cx {k[0, 2]:.1f} cy {k[1, 2]:.1f}; "
          f"k1 {d[0]:+.4f} k2 {d[1]:+.4f} p1 {d[2]:+.5f} p2 {d[3]:+.5f}")
    if result.rms_px > 1.0:
        # --square-mm only scales the board (and the distances the views were taken at): it cannot change the RMS.
        print("warning: RMS above 1 px: blurred or moving views (hold the board still), a board that is not flat "
              "(glue it on card), a wrong --marker-mm, or a lens the model does not fit (try --fit-k3)",
              file=sys.stderr)
    print(f"saved {save_intrinsics(result, intrinsics_path(args.out, prefix, args.camera))}")
    return 0
