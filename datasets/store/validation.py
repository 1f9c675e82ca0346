"""Checks one recording's arrays against its family schema."""

from __future__ import annotations

import numpy as np

from core.errors import DataValidationError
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
    lengths: dict[str, tuple[int, str]] = {}  # clock -> (length, first channel)
    for spec in schema.channels:
        if spec.name not in arrays:
            continue
        arr = arrays[spec.name]
        if arr.ndim != 1 + len(spec.shape) or any(want and got != want for got, want in zip(arr.shape[1:], spec.shape, strict=True)):
            raise DataValidationError(
                file, f"shape {tuple(arr.shape)} does not match (T, {', '.join(map(str, spec.shape))})".replace(", )", ")"),
                rec_id, spec.name,
            )
        if arr.dtype.kind != spec.kind:
            raise DataValidationError(file, f"dtype {arr.dtype} is not of kind '{spec.kind}'", rec_id, spec.name)
        clock = schema.clock_of(spec)
        if clock not in lengths:
            lengths[clock] = (arr.shape[0], spec.name)
        elif arr.shape[0] != lengths[clock][0]:
            other = lengths[clock][1]
            raise DataValidationError(file, f"length {arr.shape[0]} differs from {lengths[clock][0]} of '{other}' (same clock '{clock}')", rec_id, spec.name)
        if check_values and spec.kind == "f" and not spec.frame:
            bad = ~np.isfinite(arr)
            if bad.any():
                first = int(np.argwhere(bad)[0][0])
                raise DataValidationError(file, f"non-finite value at sample {first}", rec_id, spec.name)
    n = lengths.get(schema.time_channel, (0, ""))[0]
    if not n:
        raise DataValidationError(file, "empty recording (0 samples)", rec_id, schema.time_channel)
    for clock in lengths:
        t = arrays.get(clock)
        if t is None:
            if clock != schema.time_channel:
                raise DataValidationError(file, f"channels on clock '{clock}' but no such time channel", rec_id, clock)
            continue
        if check_values and t.shape[0] > 1:
            steps = np.diff(t)
            if (steps <= 0).any():
                first = int(np.argmax(steps <= 0)) + 1
                raise DataValidationError(file, f"timestamps not strictly increasing at sample {first}", rec_id, clock)
    return int(n)
