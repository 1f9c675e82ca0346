"""The errors a user can fix from the message alone, and how a command line reports them.

Every such error is a ``SurgforceError``; each kind also derives from the built-in exception it
refines (``ConfigError`` is a ``ValueError``, ``MissingFileError`` a ``FileNotFoundError``...), so
callers that catch the built-in keep working. A command line (``user_errors_without_traceback``)
prints these, and OmegaConf's config errors, as their message with status 1; anything else is a bug
and keeps its traceback.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager


class SurgforceError(Exception):
    """Base of the errors a user can fix: a wrong setting, bad input data, a missing file."""


class ConfigError(SurgforceError, ValueError):
    """A setting (a config key, an override, a command-line option) that cannot work; the message
    names the key and what would."""


class UnknownNameError(ConfigError, KeyError):
    """A name that is not among the valid ones (a registry entry, a column, an experiment); the
    message lists the valid names."""

    def __str__(self) -> str:   # KeyError quotes its message; this one reads as a sentence
        return str(self.args[0]) if self.args else ""


class MissingFileError(SurgforceError, FileNotFoundError):
    """A file or folder the run needs does not exist; the message names it and what writes it."""


class MissingModuleError(SurgforceError, ModuleNotFoundError):
    """A family, exporter or other plugin module that does not exist; the message names the known ones."""


class MissingRunError(SurgforceError, RuntimeError):
    """A table or study needs runs that mlflow does not hold (yet); the message names the command that makes them."""


class DataValidationError(SurgforceError, ValueError):
    """Bad input, located by file, recording (or record / line) and field.

    The message always reads ``file '<f>': recording '<r>': field '<c>': <what>`` with the
    parts that are known, so a user can find the offending value without a debugger.
    """

    def __init__(self, file: str, message: str, recording: str | None = None, field: str | None = None) -> None:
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


@contextmanager
def user_errors_without_traceback(log: logging.Logger, what: str) -> Iterator[None]:
    """Run a command line's work: a ``SurgforceError`` or an OmegaConf config error is logged as its
    message alone and ends the program with status 1; the traceback too when the environment sets
    ``HYDRA_FULL_ERROR=1`` (Hydra's own switch). Every other exception propagates with its traceback."""
    from omegaconf.errors import OmegaConfBaseException

    try:
        yield
    except (SurgforceError, OmegaConfBaseException) as exc:
        if os.environ.get("HYDRA_FULL_ERROR") == "1":
            log.exception("%s failed", what)
            raise
        log.error("%s failed: %s: %s (HYDRA_FULL_ERROR=1 shows the traceback)", what, type(exc).__name__, exc)
        raise SystemExit(1) from None
