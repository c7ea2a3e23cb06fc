"""Expected failures of the learning core: each message is one line that names the file."""

from __future__ import annotations


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: missing, incomplete, corrupt or foreign. The message is one line."""


class DiskFullError(OSError):
    """No space left for a checkpoint; the previous checkpoint is intact. ``strerror`` is the one line."""
