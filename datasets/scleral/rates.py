"""The sample rate of a scleral store, and durations in samples at it.

The rate is the store's: the ``rate_hz`` attribute the importer or the simulator wrote on each
recording's force channel (the manifest's ``sample_rate_hz`` for a store without it). The config's
``dataset.sample_rate_hz`` is null by default; a number there is an assertion, and a store
recorded at another rate is refused, naming both rates and the override. A store whose recordings
have different rates is refused too (import each rate into its own store, or resample first).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from datasets.store.errors import DataValidationError
from datasets.store.reader import RecordingStore

__all__ = ["RATE_CHANNEL", "RATE_TOLERANCE", "ms_to_samples", "recording_rate", "same_rate", "store_sample_rate", "task_sample_rate"]

RATE_CHANNEL = "force"    # the channel whose rate_hz sets the task's sampling
RATE_TOLERANCE = 0.005    # relative: rates closer than 0.5 % are one rate (a median over a jittery clock)


def ms_to_samples(ms: float, sample_rate_hz: float) -> int:
    """A duration in ms as a whole number of samples at ``sample_rate_hz``."""
    return int(round(float(ms) / 1000 * float(sample_rate_hz)))


def same_rate(a: float, b: float, tolerance: float = RATE_TOLERANCE) -> bool:
    """Whether two sample rates (Hz) agree within the relative ``tolerance``."""
    return abs(float(a) - float(b)) <= tolerance * max(abs(float(a)), abs(float(b)))


def recording_rate(store: RecordingStore, rec_id: str, channel: str = RATE_CHANNEL) -> float:
    """Sample rate (Hz) of one recording: the channel's ``rate_hz`` attribute, else the manifest's
    ``sample_rate_hz``; a recording with neither (or a non-positive rate) is refused."""
    rate = store.attrs(rec_id, channel).get("rate_hz")
    if rate is None:
        row = store.manifest.loc[store.manifest["recording_id"] == rec_id]
        rate = row["sample_rate_hz"].iloc[0] if "sample_rate_hz" in row and len(row) else None
    if rate is None or not np.isfinite(float(rate)) or float(rate) <= 0:
        raise DataValidationError(str(store.path), f"no sample rate: the '{channel}' channel has no positive rate_hz attribute and the "
                                  "manifest no sample_rate_hz (re-import the recording)", rec_id, "rate_hz")
    return float(rate)


def store_sample_rate(store: RecordingStore, ids: list[str] | None = None, channel: str = RATE_CHANNEL) -> float:
    """The one sample rate (Hz) of the recordings ``ids`` (default: all of the store). Recordings of
    different rates are refused, naming one recording of each rate."""
    ids = store.recording_ids if ids is None else list(ids)
    if not ids:
        raise DataValidationError(str(store.path), "no recordings: no sample rate", field="rate_hz")
    rates = {rid: recording_rate(store, rid, channel) for rid in ids}
    groups: dict[float, list[str]] = {}
    for rid, rate in rates.items():
        key = next((r for r in groups if same_rate(r, rate)), rate)
        groups.setdefault(key, []).append(rid)
    if len(groups) > 1:
        desc = "; ".join(f"{r:g} Hz: {len(g)} recording(s), e.g. '{g[0]}'" for r, g in sorted(groups.items()))
        raise DataValidationError(str(store.path), f"recordings of different sample rates ({desc}): the scleral task needs one rate; "
                                  "import each rate into its own store (importer.files / importer.exclude) or resample first", field="rate_hz")
    return float(np.median(list(rates.values())))


def task_sample_rate(dataset_cfg: Any, store: RecordingStore) -> float:
    """The task's sample rate: the store's (``store_sample_rate``). A number in
    ``dataset.sample_rate_hz`` must agree with it; a contradicting one is refused, naming both."""
    rate = store_sample_rate(store)
    configured = dataset_cfg.get("sample_rate_hz")
    if configured is not None and not same_rate(float(configured), rate):
        raise DataValidationError(
            str(store.path), f"dataset.sample_rate_hz={float(configured):g} contradicts the store, recorded at {rate:g} Hz (the '{RATE_CHANNEL}' "
            f"channel's rate_hz); the rate comes from the store: drop the setting (dataset.sample_rate_hz=null) or set "
            f"dataset.sample_rate_hz={rate:g}", field="sample_rate_hz")
    return rate
