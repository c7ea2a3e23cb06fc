"""Camera intrinsics from a ChArUco board: the printable board, view collection with coverage, the fit, files.

The board (OpenCV's aruco module) is a chessboard whose white squares hold ArUco markers, so every corner is
identified even when the board is partly out of view or tilted: views near the image corners, where the lens
distorts most, count as well. ``fit_intrinsics`` runs ``cv2.calibrateCamera`` on the collected corners (k1, k2,
p1, p2; k3 only on request: with a few dozen views it overfits), drops views whose error is far above the
rest and refits. Files: one YAML per camera, ``<prefix>_<camera>_intrinsics.yaml``, strictly checked on load.
"""

from __future__ import annotations

import datetime as dt
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np
import yaml

from calibration.camera_model import LensDistortion
from calibration.errors import CalibrationError, CalibrationFileError

INTRINSICS_FORMAT = "sslrl-camera-intrinsics"
INTRINSICS_VERSION = 1
MM_PER_INCH = 25.4


@dataclass(frozen=True)
class CharucoSpec:
    """A ChArUco board: squares across and down, square and marker sides in mm, the marker dictionary.

    The default (7 x 5 squares of 30 mm) is 210 x 150 mm: it fits an A4 sheet in landscape with margins.
    """

    squares_x: int = 7
    squares_y: int = 5
    square_mm: float = 30.0
    marker_mm: float = 22.0
    dictionary: str = "DICT_5X5_100"

    def __post_init__(self) -> None:
        if self.squares_x < 3 or self.squares_y < 3:
            raise ValueError(f"a ChArUco board needs at least 3 x 3 squares, got {self.squares_x} x {self.squares_y}")
        if not 0 < self.marker_mm < self.square_mm:
            raise ValueError(f"marker_mm must be in (0, square_mm), got {self.marker_mm} and {self.square_mm}")
        if not hasattr(cv2.aruco, self.dictionary):
            raise ValueError(f"unknown ArUco dictionary {self.dictionary!r} (e.g. DICT_5X5_100)")

    @property
    def size_mm(self) -> tuple[float, float]:
        return self.squares_x * self.square_mm, self.squares_y * self.square_mm

    @property
    def corner_count(self) -> int:
        return (self.squares_x - 1) * (self.squares_y - 1)

    def board(self) -> cv2.aruco.CharucoBoard:
        dictionary = cv2.aruco.getPredefinedDictionary(getattr(cv2.aruco, self.dictionary))
        return cv2.aruco.CharucoBoard((self.squares_x, self.squares_y), self.square_mm, self.marker_mm, dictionary)

    def image(self, pixels_per_mm: float, margin_mm: float = 0.0) -> np.ndarray:
        """Grey board image; without margin, pixel (c, r) covers board points [c, c+1) / pixels_per_mm (mm)."""
        w_mm, h_mm = self.size_mm
        margin = int(round(margin_mm * pixels_per_mm))
        size = (int(round(w_mm * pixels_per_mm)) + 2 * margin, int(round(h_mm * pixels_per_mm)) + 2 * margin)
        return self.board().generateImage(size, marginSize=margin, borderBits=1)


def write_board_png(spec: CharucoSpec, path: str | Path, dpi: int = 300, margin_mm: float = 10.0) -> Path:
    """The printable board as a PNG whose pHYs chunk says its resolution, so it prints at its real size."""
    if dpi < 72:
        raise ValueError(f"dpi must be at least 72, got {dpi}")
    image = spec.image(dpi / MM_PER_INCH, margin_mm)
    ok, encoded = cv2.imencode(".png", image)
    if not ok:
        raise RuntimeError("cv2.imencode failed to encode the board")
    data = encoded.tobytes()
    ppm = int(round(dpi / MM_PER_INCH * 1000))
    payload = b"pHYs" + struct.pack(">IIB", ppm, ppm, 1)
    chunk = struct.pack(">I", 9) + payload + struct.pack(">I", zlib.crc32(payload) & 0xFFFFFFFF)
    ihdr_end = 8 + 8 + 13 + 4  # signature, IHDR length + type, IHDR data, CRC
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data[:ihdr_end] + chunk + data[ihdr_end:])
    return path


@dataclass(frozen=True)
class BoardView:
    """The identified corners of one view: board points (N, 3) mm and their pixels (N, 2)."""

    object_points: np.ndarray
    image_points: np.ndarray


class BoardDetector:
    def __init__(self, spec: CharucoSpec, min_corners: int = 8) -> None:
        self.spec, self.min_corners = spec, min_corners
        self._board = spec.board()
        self._detector = cv2.aruco.CharucoDetector(self._board)
        self.last_markers = 0  # markers of the dictionary in the last image, board or not

    def detect(self, image: np.ndarray) -> BoardView | None:
        """Corners of the board in an RGB or grey image; None with fewer than ``min_corners``."""
        grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
        corners, ids, _, marker_ids = self._detector.detectBoard(grey)
        self.last_markers = 0 if marker_ids is None else len(marker_ids)
        if corners is None or ids is None or len(ids) < self.min_corners:
            return None
        obj, img = self._board.matchImagePoints(corners, ids)
        obj, img = np.asarray(obj, np.float64).reshape(-1, 3), np.asarray(img, np.float64).reshape(-1, 2)
        if len(obj) < self.min_corners or self._board.checkCharucoCornersCollinear(ids):
            return None
        return BoardView(obj, img)


@dataclass
class Coverage:
    """Which cells of a coarse image grid have seen board corners, to tell the operator where to move it."""

    image_size: tuple[int, int]
    cells: tuple[int, int] = (4, 3)
    min_corners_per_cell: int = 3
    counts: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        self.counts = np.zeros((self.cells[1], self.cells[0]), dtype=int)

    def add(self, view: BoardView) -> None:
        w, h = self.image_size
        cx = np.clip((view.image_points[:, 0] / w * self.cells[0]).astype(int), 0, self.cells[0] - 1)
        cy = np.clip((view.image_points[:, 1] / h * self.cells[1]).astype(int), 0, self.cells[1] - 1)
        np.add.at(self.counts, (cy, cx), 1)

    @property
    def covered(self) -> int:
        return int((self.counts >= self.min_corners_per_cell).sum())

    @property
    def complete(self) -> bool:
        return self.covered == self.counts.size

    def missing(self) -> list[str]:
        """The cells still needed, in words ("top left", "middle centre-right", ...)."""
        rows = {3: ("top", "middle", "bottom")}.get(self.cells[1], tuple(f"row {i + 1}" for i in range(self.cells[1])))
        cols = {4: ("left", "centre-left", "centre-right", "right"), 3: ("left", "centre", "right")}.get(
            self.cells[0], tuple(f"column {i + 1}" for i in range(self.cells[0])))
        return [f"{rows[r]} {cols[c]}" for r, c in zip(*np.nonzero(self.counts < self.min_corners_per_cell),
                                                         strict=True)]

    def render(self) -> str:
        """One line, rows separated by '/': '#' covered, '.' still needed (top row first)."""
        rows = ["".join("#" if c >= self.min_corners_per_cell else "." for c in row) for row in self.counts]
        return f"coverage {self.covered}/{self.counts.size} [{'/'.join(rows)}]"


@dataclass(frozen=True)
class CameraIntrinsics:
    camera: str
    image_size: tuple[int, int]
    lens: LensDistortion
    rms_px: float
    views_used: int
    views_rejected: int
    board: CharucoSpec
    created_utc: str
    camera_id: str = ""  # serial number or USB path of the camera that was calibrated

    def check_image_size(self, width: int, height: int) -> None:
        if (width, height) != tuple(self.image_size):
            raise CalibrationFileError(
                f"intrinsics of camera {self.camera!r} were fitted at {self.image_size[0]}x{self.image_size[1]} "
                f"but frames are {width}x{height}: rerun `sslrl calibrate intrinsics --camera {self.camera}`"
            )


def fit_intrinsics(
    views: list[BoardView],
    image_size: tuple[int, int],
    camera: str,
    board: CharucoSpec,
    fit_k3: bool = False,
    min_views: int = 8,
    reject_factor: float = 3.0,
    camera_id: str = "",
) -> CameraIntrinsics:
    """Camera matrix and distortion from board views; CalibrationError when the views cannot determine them."""
    if len(views) < min_views:
        raise CalibrationError(
            f"camera {camera!r}: {len(views)} board views, need at least {min_views}: show the board tilted, "
            "near every edge and corner of the image"
        )
    flags = 0 if fit_k3 else cv2.CALIB_FIX_K3
    kept = list(views)
    rejected = 0
    for _ in range(3):
        rms, k, dist, rvecs, tvecs = cv2.calibrateCamera(
            [v.object_points.astype(np.float32) for v in kept],
            [v.image_points.astype(np.float32) for v in kept],
            tuple(image_size),
            None,
            None,
            flags=flags,
        )
        per_view = []
        for v, rvec, tvec in zip(kept, rvecs, tvecs, strict=True):
            projected, _ = cv2.projectPoints(v.object_points, rvec, tvec, k, dist)
            per_view.append(float(np.sqrt(np.mean(np.sum((projected.reshape(-1, 2) - v.image_points) ** 2, 1)))))
        per_view = np.asarray(per_view)
        bad = per_view > reject_factor * max(np.median(per_view), 0.05)
        if not bad.any() or len(kept) - bad.sum() < min_views:
            break
        rejected += int(bad.sum())
        kept = [v for v, b in zip(kept, bad, strict=True) if not b]
    if not np.all(np.isfinite(k)) or not np.all(np.isfinite(dist)) or not np.isfinite(rms):
        raise CalibrationError(f"camera {camera!r}: the intrinsics fit diverged; collect more varied views")
    return CameraIntrinsics(
        camera=camera,
        image_size=(int(image_size[0]), int(image_size[1])),
        lens=LensDistortion(k, np.asarray(dist, np.float64).reshape(-1)[:5]),
        rms_px=float(rms),
        views_used=len(kept),
        views_rejected=rejected,
        board=board,
        created_utc=dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat(),
        camera_id=camera_id,
    )


def intrinsics_path(directory: str | Path, prefix: str, camera: str) -> Path:
    return Path(directory) / f"{prefix}_{camera}_intrinsics.yaml"


def save_intrinsics(intrinsics: CameraIntrinsics, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    b = intrinsics.board
    doc = {
        "format": INTRINSICS_FORMAT,
        "version": INTRINSICS_VERSION,
        "camera": intrinsics.camera,
        "camera_id": intrinsics.camera_id,
        "image_size": {"width": intrinsics.image_size[0], "height": intrinsics.image_size[1]},
        "created_utc": intrinsics.created_utc,
        "camera_matrix": intrinsics.lens.camera_matrix.tolist(),
        "dist_coeffs": intrinsics.lens.dist_coeffs.tolist(),
        "rms_px": float(intrinsics.rms_px),
        "views_used": int(intrinsics.views_used),
        "views_rejected": int(intrinsics.views_rejected),
        "board": {"squares_x": b.squares_x, "squares_y": b.squares_y, "square_mm": b.square_mm,
                  "marker_mm": b.marker_mm, "dictionary": b.dictionary},
    }
    path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    return path


def load_intrinsics(
    path: str | Path, camera: str | None = None, image_size: tuple[int, int] | None = None
) -> CameraIntrinsics:
    path = Path(path)
    where = str(path)
    if not path.is_file():
        raise CalibrationFileError(f"no intrinsics at {path}: run `sslrl calibrate intrinsics`")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise CalibrationFileError(f"{where} is not valid YAML ({exc})") from exc
    if not isinstance(doc, dict) or doc.get("format") != INTRINSICS_FORMAT:
        raise CalibrationFileError(f"{where}: not an {INTRINSICS_FORMAT!r} file")
    if doc.get("version") != INTRINSICS_VERSION:
        raise CalibrationFileError(f"{where}: version {doc.get('version')!r} is not {INTRINSICS_VERSION}")
    try:
        name = str(doc["camera"])
        size = (int(doc["image_size"]["width"]), int(doc["image_size"]["height"]))
        lens = LensDistortion(np.asarray(doc["camera_matrix"], float), np.asarray(doc["dist_coeffs"], float))
        rms = float(doc["rms_px"])
        board = CharucoSpec(**doc["board"])
        result = CameraIntrinsics(name, size, lens, rms, int(doc["views_used"]), int(doc["views_rejected"]), board,
                                  str(doc["created_utc"]), str(doc.get("camera_id", "")))
    except (KeyError, TypeError, ValueError) as exc:
        raise CalibrationFileError(f"{where}: incomplete or invalid intrinsics ({exc}); rerun the fit") from exc
    if not np.isfinite(rms) or rms < 0 or size[0] <= 0 or size[1] <= 0:
        raise CalibrationFileError(f"{where}: rms_px {rms} or image size {size} is invalid")
    if camera is not None and name != camera:
        raise CalibrationFileError(f"{where} holds the intrinsics of camera {name!r}, not {camera!r}")
    if image_size is not None:
        result.check_image_size(*image_size)
    return result
