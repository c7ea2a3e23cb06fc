"""Saved calibrations: one YAML file per camera, checked strictly on load.

A file records what is needed to trust it later: format and version, camera name, image size, the model,
the tag that was used, the quality figures of the fit and when it was made. Loading checks every field and
optionally that the file belongs to the camera and image size at hand; a mismatch is an error, never a
silent rescale (a 3x4 map fitted at 640x480 is wrong for any other resolution).
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from calibration.camera_model import LensDistortion, ProjectiveCameraModel, ResidualStats
from calibration.errors import CalibrationFileError

FILE_FORMAT = "sslrl-camera-calibration"
FORMAT_VERSION = 1
MODEL_TYPE = "projective_3x4"


@dataclass(frozen=True)
class CalibrationQuality:
    """How well a fit explains the data; px figures are reprojection errors, mm figures 3-D errors."""

    points_collected: int  # tag detections of this camera
    points_used: int  # training points kept by the outlier rejection
    outliers_rejected: int  # training points the fit rejected
    heldout_points: int  # held-out points within the RANSAC threshold of the fitted camera
    heldout_rejected: int  # held-out points beyond it (counted, gated, and still in the error figures)
    reprojection_px: ResidualStats  # training inliers
    heldout_px: ResidualStats
    heldout_mm: ResidualStats  # pixel + true height -> 3-D point, against the robot's own coordinates
    # Detector error at the cube's height, the cube placed by the arm at known spots (None: not checked).
    on_table_mm: ResidualStats | None = None
    # How far off the cube's height the map puts those detections (a tag offset wrong in z; None: not checked).
    on_table_height_error_mm: float | None = None


@dataclass(frozen=True)
class CameraCalibration:
    """The 2D<->3D map of one camera and the facts that say when it applies."""

    camera: str
    image_size: tuple[int, int]  # (width, height)
    model: ProjectiveCameraModel
    quality: CalibrationQuality
    tag_id: int
    tag_offset_mm: tuple[float, float, float]
    created_utc: str
    source: str = ""
    camera_id: str = ""  # serial number or USB path of the camera (from its intrinsics), "" when unknown

    def check_image_size(self, width: int, height: int) -> None:
        if (width, height) != tuple(self.image_size):
            raise CalibrationFileError(
                f"calibration of camera {self.camera!r} was made at "
                f"{self.image_size[0]}x{self.image_size[1]} "
                f"but frames are {width}x{height}: recalibrate at this resolution or set the camera back"
            )


def utc_now_iso() -> str:
    return dt.datetime.now(dt.UTC).replace(microsecond=0).isoformat()


def save_calibration(calibration: CameraCalibration, path: str | Path) -> Path:
    """Write one camera's calibration as YAML (parent folders are created)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    model = calibration.model
    doc = {
        "format": FILE_FORMAT,
        "version": FORMAT_VERSION,
        "camera": calibration.camera,
        "image_size": {"width": int(calibration.image_size[0]), "height": int(calibration.image_size[1])},
        "created_utc": calibration.created_utc,
        "source": calibration.source,
        "camera_id": calibration.camera_id,
        "tag": {"id": int(calibration.tag_id), "offset_mm": [float(v) for v in calibration.tag_offset_mm]},
        "model": {
            "type": MODEL_TYPE,
            "units": "robot frame mm -> raw image pixels (OpenCV convention, pixel centres at integers)",
            "projection": model.projection.tolist(),
            "lens": None
            if model.lens is None
            else {
                "camera_matrix": model.lens.camera_matrix.tolist(),
                "dist_coeffs": model.lens.dist_coeffs.tolist(),
            },
        },
        "quality": _quality_to_dict(calibration.quality),
    }
    path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=None))
    return path


def load_calibration(
    path: str | Path, camera: str | None = None, image_size: tuple[int, int] | None = None
) -> CameraCalibration:
    """Read and check a calibration file; ``camera`` and ``image_size`` (w, h) must match when given."""
    path = Path(path)
    if not path.is_file():
        raise CalibrationFileError(f"no calibration file at {path}: run `sslrl calibrate` for this camera")
    try:
        doc = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise CalibrationFileError(
            f"{path} is not valid YAML ({exc}); recalibrate or restore the file"
        ) from exc
    if not isinstance(doc, dict):
        raise CalibrationFileError(f"{path} does not hold a calibration mapping")
    where = str(path)
    if doc.get("format") != FILE_FORMAT:
        raise CalibrationFileError(f"{where}: format is {doc.get('format')!r}, expected {FILE_FORMAT!r}")
    if doc.get("version") != FORMAT_VERSION:
        raise CalibrationFileError(
            f"{where}: calibration format version {doc.get('version')!r} is not the "
            f"supported version {FORMAT_VERSION}: recalibrate with this software"
        )
    name = _require(doc, "camera", str, where)
    if camera is not None and name != camera:
        raise CalibrationFileError(f"{where} is the calibration of camera {name!r}, not {camera!r}")
    size_doc = _require(doc, "image_size", dict, where)
    size = (
        _require(size_doc, "width", int, where + " image_size"),
        _require(size_doc, "height", int, where + " image_size"),
    )
    if size[0] <= 0 or size[1] <= 0:
        raise CalibrationFileError(f"{where}: image size must be positive, got {size}")
    if image_size is not None and tuple(image_size) != size:
        raise CalibrationFileError(
            f"{where} was made at {size[0]}x{size[1]}, but frames are "
            f"{image_size[0]}x{image_size[1]}: recalibrate at this resolution"
        )
    created = _require(doc, "created_utc", str, where)
    try:
        dt.datetime.fromisoformat(created)
    except ValueError as exc:
        raise CalibrationFileError(f"{where}: created_utc {created!r} is not an ISO 8601 time") from exc
    tag = _require(doc, "tag", dict, where)
    tag_offset = _matrix(_require(tag, "offset_mm", list, where + " tag"), (3,), where + " tag offset_mm")
    model = _model_from_dict(_require(doc, "model", dict, where), where)
    quality = _quality_from_dict(_require(doc, "quality", dict, where), where)
    return CameraCalibration(
        camera=name,
        image_size=size,
        model=model,
        quality=quality,
        tag_id=_require(tag, "id", int, where + " tag"),
        tag_offset_mm=tuple(float(v) for v in tag_offset),
        created_utc=created,
        source=str(doc.get("source", "")),
        camera_id=str(doc.get("camera_id", "") or ""),
    )


# --------------------------------------------------------------------------------------------- internals


def _require(doc: dict, key: str, kind: type, where: str) -> Any:
    if key not in doc:
        raise CalibrationFileError(f"{where}: missing field {key!r}; the file is incomplete, recalibrate")
    value = doc[key]
    if kind is int and (isinstance(value, bool) or not isinstance(value, int)):
        raise CalibrationFileError(f"{where}: field {key!r} must be an integer, got {value!r}")
    if not isinstance(value, kind):
        raise CalibrationFileError(
            f"{where}: field {key!r} must be a {kind.__name__}, got {type(value).__name__}"
        )
    return value


def _matrix(value: Any, shape: tuple[int, ...], where: str) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise CalibrationFileError(f"{where}: expected numbers of shape {shape}") from exc
    if arr.shape != shape or not np.all(np.isfinite(arr)):
        raise CalibrationFileError(
            f"{where}: expected finite numbers of shape {shape}, got shape {arr.shape}"
        )
    return arr


def _model_from_dict(doc: dict, where: str) -> ProjectiveCameraModel:
    if doc.get("type") != MODEL_TYPE:
        raise CalibrationFileError(f"{where}: model type {doc.get('type')!r} is not {MODEL_TYPE!r}")
    projection = _matrix(doc.get("projection"), (3, 4), where + " model projection")
    lens_doc = doc.get("lens")
    lens = None
    if lens_doc is not None:
        if not isinstance(lens_doc, dict):
            raise CalibrationFileError(f"{where}: model lens must be a mapping or null")
        coeffs = np.asarray(lens_doc.get("dist_coeffs", []), dtype=np.float64)
        try:
            lens = LensDistortion(
                _matrix(lens_doc.get("camera_matrix"), (3, 3), where + " lens camera_matrix"), coeffs
            )
        except ValueError as exc:
            raise CalibrationFileError(f"{where}: {exc}") from exc
    try:
        return ProjectiveCameraModel(projection, lens)
    except ValueError as exc:
        raise CalibrationFileError(f"{where}: {exc}") from exc


def _stats_to_dict(stats: ResidualStats) -> dict:
    return {
        f.name: (int(v) if f.name == "count" else (None if math.isnan(v) else float(v)))
        for f in dataclasses.fields(stats)
        for v in [getattr(stats, f.name)]
    }


def _quality_to_dict(quality: CalibrationQuality) -> dict:
    out: dict[str, Any] = {}
    for f in dataclasses.fields(quality):
        value = getattr(quality, f.name)
        if value is None:
            out[f.name] = None
        else:
            out[f.name] = (_stats_to_dict(value) if isinstance(value, ResidualStats)
                           else float(value) if isinstance(value, float) else int(value))
    return out


_OPTIONAL_QUALITY = ("on_table_mm", "on_table_height_error_mm")


def _quality_from_dict(doc: dict, where: str) -> CalibrationQuality:
    values: dict[str, Any] = {}
    for f in dataclasses.fields(CalibrationQuality):
        if f.name in _OPTIONAL_QUALITY and doc.get(f.name) is None:
            values[f.name] = None
            continue
        if f.name not in doc:
            raise CalibrationFileError(
                f"{where}: quality lacks {f.name!r}; the file is incomplete, recalibrate"
            )
        raw = doc[f.name]
        if f.type in ("int", int):
            values[f.name] = _require(doc, f.name, int, where + " quality")
            continue
        if f.type in ("float | None", float):
            if isinstance(raw, bool) or not isinstance(raw, int | float):
                raise CalibrationFileError(f"{where}: quality {f.name!r} must be a number, got {raw!r}")
            values[f.name] = float(raw)
            continue
        if not isinstance(raw, dict):
            raise CalibrationFileError(f"{where}: quality {f.name!r} must be a mapping of statistics")
        stats = {}
        for s in dataclasses.fields(ResidualStats):
            if s.name not in raw:
                raise CalibrationFileError(f"{where}: quality {f.name!r} lacks {s.name!r}")
            v = raw[s.name]
            if s.name == "count":
                stats[s.name] = _require(raw, "count", int, f"{where} quality {f.name}")
            elif v is None:
                stats[s.name] = float("nan")
            elif isinstance(v, int | float) and not isinstance(v, bool):
                stats[s.name] = float(v)
            else:
                raise CalibrationFileError(f"{where}: quality {f.name}.{s.name} must be a number, got {v!r}")
        values[f.name] = ResidualStats(**stats)
    return CalibrationQuality(**values)
