"""The sample rate of a scleral store, and durations in samples at it.

The rate is the store's: the ``rate_hz`` attribute the importer or the simulator wrote on each
recording's force channel (the manifest's ``sample_rate_hz`` for a store without it). The config's
``dataset.sample_rate_hz`` is null by default; a number there is an assertion, and a store
recorded at another rate is refused, naming both rates and the override. A store whose recordings
have different rates is refused too (import each rate into its own store, or resample first).
Every setting in ms becomes a count of samples, which holds only on a regular clock: a recording
whose time steps leave 0.5-1.5 sample periods (a gap of dropped samples, a burst) or whose clock
contradicts its rate is refused, naming the recording and the first bad step (``check_clock``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from core.errors import DataValidationError
from datasets.store.rates import RATE_TOLERANCE, check_configured_rate, refuse_mixed_rates, same_rate
from datasets.store.reader import RecordingStore

__all__ = ["CLOCK_TOLERANCE", "RATE_CHANNEL", "RATE_TOLERANCE", "check_clock", "ms_to_samples", "recording_rate", "same_rate",
           "store_sample_rate", "task_sample_rate"]

RATE_CHANNEL = "force"    # the channel whose rate_hz sets the task's sampling
CLOCK_TOLERANCE = 0.5     # a time step may differ from the sample period by half a period (jitter), no more


def ms_to_samples(ms: float, sample_rate_hz: float) -> int:
    """A duration in ms as a whole number of samples at ``sample_rate_hz``."""
    return int(round(float(ms) / 1000 * float(sample_rate_hz)))


def check_clock(time_s: np.ndarray, rate_hz: float, file: str, rec_id: str, field: str = "time") -> None:
    """Refuse a (T,) time axis (s) that is not a regular clock at ``rate_hz``: its median step more
    than ``RATE_TOLERANCE`` from the period, or any step outside (1 +- ``CLOCK_TOLERANCE``) periods
    (a gap: dropped samples; a burst). The error names the file, the recording and the first bad step."""
    t = np.asarray(time_s, dtype=float)
    if len(t) < 2:
        return
    steps, period = np.diff(t), 1.0 / float(rate_hz)
    median = float(np.median(steps))
    if not same_rate(1.0 / median if median > 0 else 0.0, float(rate_hz)):
        raise DataValidationError(file, f"the clock's median step {median * 1e3:.4g} ms ({1.0 / median if median > 0 else 0.0:g} Hz) "
                                        f"contradicts the recorded rate {float(rate_hz):g} Hz (rate_hz): re-import the recording", rec_id, field)
    bad = np.flatnonzero(np.abs(steps - period) > CLOCK_TOLERANCE * period)
    if len(bad):
        i = int(bad[0])
        kind = "a gap" if steps[i] > period else "a burst"
        raise DataValidationError(file, f"the clock is not regular at {float(rate_hz):g} Hz: {len(bad)} time step(s) outside "
                                        f"{1 - CLOCK_TOLERANCE:g}-{1 + CLOCK_TOLERANCE:g} sample periods, the first at t = {t[i]:.6g} s "
                                        f"({steps[i] * 1e3:.4g} ms = {steps[i] / period:.3g} periods: {kind}); windows and horizons "
                                        "are counted in samples: resample onto a regular clock or split the recording at the gap",
                                  rec_id, field)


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
    different rates, or with an irregular clock (``check_clock``), are refused, naming one recording."""
    ids = store.recording_ids if ids is None else list(ids)
    if not ids:
        raise DataValidationError(str(store.path), "no recordings: no sample rate", field="rate_hz")
    rates = {rid: recording_rate(store, rid, channel) for rid in ids}
    for rid, rate in rates.items():
        if store.has_channel(rid, "time"):
            check_clock(store.read(rid, "time"), rate, str(store.path), rid)
    refuse_mixed_rates(str(store.path), rates, "the scleral task needs one rate; import each rate into its own store "
                       "(importer.files / importer.exclude) or resample first")
    return float(np.median(list(rates.values())))


def task_sample_rate(dataset_cfg: Any, store: RecordingStore) -> float:
    """The task's sample rate: the store's (``store_sample_rate``). A number in
    ``dataset.sample_rate_hz`` must agree with it; a contradicting one is refused, naming both."""
    return check_configured_rate(str(store.path), dataset_cfg, store_sample_rate(store), RATE_CHANNEL)
