"""The error policy of every ``sslrl`` command.

Expected failures (bad user input, a corrupt or foreign file, a missing device, a full disk) are one line on
stderr naming the file or option, and exit status 2. Everything else is a bug and keeps its traceback.
Modules raise the expected kinds with a message that already names the file or option:

- ``ConfigError`` / ``ValueError``: an option or a file's content that cannot be used;
- ``FileNotFoundError`` / ``FileExistsError`` / ``PermissionError`` / ``IsADirectoryError``: paths;
- ``CheckpointError``: a missing, torn, corrupt or foreign checkpoint; ``DiskFullError`` or any ENOSPC;
- ``FaultLimitError``: an environment (the robot) that kept failing; the run is checkpointed.
"""

from __future__ import annotations

import argparse
import contextlib
import errno
from collections.abc import Iterator
from typing import NoReturn

from sslrl_core.errors import DiskFullError, FaultLimitError

EXIT_EXPECTED = 2
EXIT_INTERRUPTED = 130

EXPECTED = (ValueError, FileNotFoundError, FileExistsError, PermissionError, IsADirectoryError, NotADirectoryError,
            FaultLimitError)
"""Exception types whose message is the whole story (ConfigError and CheckpointError are ValueErrors)."""


class OneLineParser(argparse.ArgumentParser):
    """An argparse parser whose errors are one line naming the option and exit 2, without the usage block
    (``--help`` shows it); the subcommands' parsers are of this class too."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_EXPECTED, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


@contextlib.contextmanager
def one_line_argparse_errors() -> Iterator[None]:
    """Every argparse parser made meanwhile errs in one line: the routines' own parsers that a passthrough
    subcommand hands its arguments to (calibration, the serial emulator), which also run standalone."""
    original = argparse.ArgumentParser.error
    argparse.ArgumentParser.error = OneLineParser.error  # type: ignore[method-assign]
    try:
        yield
    finally:
        argparse.ArgumentParser.error = original  # type: ignore[method-assign]


def expected_message(exc: BaseException) -> str | None:
    """The one line to print for an expected failure, or None when ``exc`` is a bug (keep its traceback)."""
    if isinstance(exc, DiskFullError):
        return exc.strerror
    if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
        where = f" writing {exc.filename}" if exc.filename else ""
        return f"no space left on the device{where}; free space and run again"
    if isinstance(exc, EXPECTED):
        if isinstance(exc, OSError) and exc.filename and exc.strerror:
            return f"{exc.filename}: {exc.strerror}"
        return one_line(exc)
    return None


def one_line(exc: BaseException) -> str:
    """The first line of an exception's message (its type when it has none)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
