"""The one error type for bad recordings, stores and raw files, and how a command line reports
errors a user can fix (the message, no traceback)."""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager


class DataValidationError(ValueError):
    """Bad input, located by file, recording (or record / line) and field.

    The message always reads ``file '<f>': recording '<r>': field '<c>': <what>`` with the
    parts that are known, so a user can find the offending value without a debugger.
    """

    def __init__(
        self,
        file: str,
        message: str,
        recording: str | None = None,
        field: str | None = None,
    ) -> None:
        self.file = str(file)
        self.recording = recording
        self.field = field
        self.reason = message
        parts = [f"file '{self.file}'"]
        if recording is not None:
            parts.append(f"recording '{recording}'")
        if field is not None:
            parts.append(f"field '{field}'")
        super().__init__(": ".join(parts) + ": " + message)


# Errors a user can fix from the message alone: bad data, a missing file, a wrong setting.
USER_ERRORS: tuple[type[BaseException], ...] = (DataValidationError, FileNotFoundError, ValueError, KeyError, ModuleNotFoundError)


@contextmanager
def user_errors_without_traceback(log: logging.Logger, what: str) -> Iterator[None]:
    """Run a command line's work: a data or config error (``USER_ERRORS``, OmegaConf's errors) is
    logged as its located message alone and ends the program with status 1; the traceback too when
    the environment sets ``HYDRA_FULL_ERROR=1`` (Hydra's own switch). Other exceptions propagate."""
    from omegaconf.errors import OmegaConfBaseException

    try:
        yield
    except (*USER_ERRORS, OmegaConfBaseException) as exc:
        if os.environ.get("HYDRA_FULL_ERROR") == "1":
            log.exception("%s failed", what)
            raise
        message = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)
        log.error("%s failed: %s: %s (HYDRA_FULL_ERROR=1 shows the traceback)", what, type(exc).__name__, message)
        raise SystemExit(1) from None
