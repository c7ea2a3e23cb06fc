"""Expected failures of the learning core: each message is one line that names the file."""

from __future__ import annotations


class CheckpointError(ValueError):
    """A checkpoint that cannot be used: missing, incomplete, corrupt or foreign. The message is one line."""


class DiskFullError(OSError):
    """No space left for a checkpoint; the previous checkpoint is intact. ``strerror`` is the one line."""


class EnvFault(RuntimeError):
    """A transient failure of a real environment (a reset that failed, a frame, reward or result that timed out,
    a lost link): the workspace ends the episode there without storing the failed step, checkpoints, waits and
    retries, up to ``TrainConfig.fault_retries`` times in a row."""

    def __init__(self, message: str, action: str = "", needs_operator: bool = False) -> None:
        super().__init__(message)
        self.action = action
        """What the operator should do, if anything (empty: the run retries by itself)."""
        self.needs_operator = needs_operator
        """A fault no retry can clear (a lost link, no power): an env that can hold the arm for a person
        (``hold_for_operator``) is asked to, instead of retrying."""


class FaultLimitError(RuntimeError):
    """An environment kept failing past the retry limit; the run is checkpointed. The message is one line."""
