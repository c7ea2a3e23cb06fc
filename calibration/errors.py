"""Errors of the calibration package, in one place so every module raises the same types."""

from __future__ import annotations


class ImageFormatError(ValueError):
    """An image is not what a detector accepts (type, dtype, shape, channels, size)."""


class CalibrationError(RuntimeError):
    """A calibration fit was refused; the message says why and what to do about it."""


class CalibrationFileError(ValueError):
    """A saved calibration file is missing, malformed, of another version or for another camera/image size."""
