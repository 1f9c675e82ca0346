"""Checks one recording's arrays against its family schema."""

from __future__ import annotations

import numpy as np

from datasets.store.errors import DataValidationError
from datasets.store.schema import FamilySchema


def validate_recording(
    file: str, rec_id: str, arrays: dict[str, np.ndarray], schema: FamilySchema, check_values: bool = True
) -> int:
    """Raise ``DataValidationError`` for a bad recording; return its sample count T.

    Checks: missing and extra channels, per-sample shape, dtype kind, one common length, no empty
    recording, finite float samples (``check_values``; frame channels are not scanned), and strictly
    increasing timestamps.
    """
    names = set(schema.names)
    for extra in sorted(set(arrays) - names):
        raise DataValidationError(file, f"extra channel not in the '{schema.family}' schema {sorted(names)}", rec_id, extra)
    for spec in schema.channels:
        if spec.required and spec.name not in arrays:
            raise DataValidationError(file, "missing required channel", rec_id, spec.name)
    n: int | None = None
    for spec in schema.channels:
        if spec.name not in arrays:
            continue
        arr = arrays[spec.name]
        if arr.ndim != 1 + len(spec.shape) or tuple(arr.shape[1:]) != tuple(spec.shape):
            raise DataValidationError(
                file, f"shape {tuple(arr.shape)} does not match (T, {', '.join(map(str, spec.shape))})".replace(", )", ")"),
                rec_id, spec.name,
            )
        if arr.dtype.kind != spec.kind:
            raise DataValidationError(file, f"dtype {arr.dtype} is not of kind '{spec.kind}'", rec_id, spec.name)
        if n is None:
            n = arr.shape[0]
        elif arr.shape[0] != n:
            raise DataValidationError(file, f"length {arr.shape[0]} differs from {n} of the other channels", rec_id, spec.name)
        if check_values and spec.kind == "f" and not spec.frame:
            bad = ~np.isfinite(arr)
            if bad.any():
                first = int(np.argwhere(bad)[0][0])
                raise DataValidationError(file, f"non-finite value at sample {first}", rec_id, spec.name)
    if not n:
        raise DataValidationError(file, "empty recording (0 samples)", rec_id, schema.time_channel)
    t = arrays.get(schema.time_channel)
    if check_values and t is not None and t.shape[0] > 1:
        steps = np.diff(t)
        if (steps <= 0).any():
            first = int(np.argmax(steps <= 0)) + 1
            raise DataValidationError(file, f"timestamps not strictly increasing at sample {first}", rec_id, schema.time_channel)
    return int(n)
