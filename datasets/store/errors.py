"""The one error type for bad recordings, stores and raw files."""

from __future__ import annotations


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
