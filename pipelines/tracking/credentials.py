"""Credentials out of what reaches mlflow and the logs."""

from __future__ import annotations

import re
from typing import Any

_CREDENTIALS = re.compile(r"(?P<scheme>[A-Za-z][A-Za-z0-9+.-]*://[^/@:\s]+):[^@/\s]+@")


def redact_credentials(value: Any) -> Any:
    """``value`` (a string, or dicts / lists of them) with the password of every URL replaced by ``***``
    (``postgresql://user:secret@host/db`` -> ``postgresql://user:***@host/db``): what goes to mlflow
    and the logs never carries a database password (an Optuna storage, a tracking URI)."""
    if isinstance(value, str):
        return _CREDENTIALS.sub(r"\g<scheme>:***@", value)
    if isinstance(value, dict):
        return {k: redact_credentials(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(redact_credentials(v) for v in value)
    return value
