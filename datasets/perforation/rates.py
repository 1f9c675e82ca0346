"""The sample rate of a perforation store, and the task's durations in samples at it.

The rate is the store's: the ``rate_hz`` attribute the importer or the simulator wrote on each
recording's force channel (the manifest's ``sample_rate_hz`` for a store without it); 1000 Hz for
the simulated store. ``dataset.sample_rate_hz`` is null by default; a number there is an assertion,
and a store recorded at another rate is refused, naming both rates and the override (as the scleral
family does). A store whose recordings have different rates is refused too (import each rate into
its own store).

Every setting of the task is given in seconds and converted at that rate (``task_durations``):
``dataset.sampling.{train,val,eval}_step_s`` (one sample / window every ... s) and the model's
``window.{history_s,stride_s}`` (a history of ``history_s`` seen every ``stride_s``: history_s /
stride_s steps). At 1000 Hz the defaults give the former sample counts exactly (train_step 4,
val_step 4, eval_step 1; the GRU's 20 steps of 5 samples; one step for the SVM and the rule). The
former sample-count keys (``dataset.sampling.train_step``, ``model.window.history``, ...) are
refused with the key that replaces them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from core.errors import ConfigError, DataValidationError
from datasets.store.rates import RATE_TOLERANCE, check_configured_rate, refuse_mixed_rates, same_rate
from datasets.store.reader import RecordingStore

__all__ = ["RATE_TOLERANCE", "SAMPLE_KEYS", "WINDOW_KEYS", "same_rate", "seconds_to_samples", "store_sample_rate", "task_durations",
           "task_sample_rate"]

SAMPLE_KEYS = {"train_step": "train_step_s", "val_step": "val_step_s", "eval_step": "eval_step_s"}   # dataset.sampling
WINDOW_KEYS = {"history": "history_s", "stride": "stride_s"}                                         # model.window


def seconds_to_samples(seconds: float, sample_rate_hz: float, key: str) -> int:
    """A duration in s as a whole number of samples (at least 1) at ``sample_rate_hz``; ``key`` names
    the setting in the error for a duration that is not positive."""
    s = float(seconds)
    if not s > 0:
        raise ConfigError(f"{key}={seconds!r}: a duration in seconds must be positive")
    return max(1, int(round(s * float(sample_rate_hz))))


def _rate(store: RecordingStore, rid: str, row: dict[str, Any]) -> float:
    rate = store.attrs(rid, "force").get("rate_hz", row.get("sample_rate_hz"))
    if rate is None or not np.isfinite(float(rate)) or float(rate) <= 0:
        raise DataValidationError(str(store.path), "no sample rate: the 'force' channel has no positive rate_hz attribute and the manifest "
                                  "no sample_rate_hz (re-import the recording)", rid, "rate_hz")
    return float(rate)


def store_sample_rate(store: RecordingStore) -> float:
    """The one sample rate (Hz) of the store's recordings; recordings of different rates are refused,
    naming one recording of each."""
    rows = store.manifest.set_index("recording_id").to_dict("index")
    return refuse_mixed_rates(str(store.path), {rid: _rate(store, rid, row) for rid, row in rows.items()},
                              "the perforation task counts its steps and windows in samples of one rate; import each rate into its own store")


def task_sample_rate(dataset_cfg: Any, store: RecordingStore) -> float:
    """The task's sample rate: the store's (``store_sample_rate``). A number in
    ``dataset.sample_rate_hz`` must agree with it; a contradicting one is refused, naming both."""
    return check_configured_rate(str(store.path), dataset_cfg, store_sample_rate(store), "force")


def task_durations(sampling: Any, window: Any, sample_rate_hz: float) -> dict[str, int]:
    """The task's steps and window in samples at ``sample_rate_hz``: train_step, val_step,
    eval_step (``dataset.sampling.*_s``), history (steps) and history_stride (samples) from
    ``model.window.history_s`` / ``stride_s`` (absent: one step, the current sample). The former
    sample-count keys are refused, naming the key in seconds that replaces them."""
    sampling, window = dict(sampling or {}), dict(window or {})
    fs = float(sample_rate_hz)
    for old, new in SAMPLE_KEYS.items():
        if old in sampling:
            raise ConfigError(f"dataset.sampling.{old} (samples) is replaced by dataset.sampling.{new} in seconds, converted at the store's "
                             f"rate ({fs:g} Hz: {old}={sampling[old]} is {new}={float(sampling[old]) / fs:g})")
    for old, new in WINDOW_KEYS.items():
        if old in window:
            raise ConfigError(f"model.window.{old} ({'steps' if old == 'history' else 'samples'}) is replaced by model.window.{new} in seconds "
                             f"(history_s: the span seen, stride_s: the time between its steps; history = history_s / stride_s steps), "
                             f"converted at the store's rate ({fs:g} Hz)")
    train = seconds_to_samples(sampling.get("train_step_s", 1.0 / fs), fs, "dataset.sampling.train_step_s")
    evaluate = seconds_to_samples(sampling.get("eval_step_s", 1.0 / fs), fs, "dataset.sampling.eval_step_s")
    val = seconds_to_samples(sampling["val_step_s"], fs, "dataset.sampling.val_step_s") if "val_step_s" in sampling else evaluate
    stride_s = float(window.get("stride_s", 1.0 / fs))
    stride = seconds_to_samples(stride_s, fs, "model.window.stride_s")
    history_s = float(window.get("history_s", stride_s))
    if not history_s > 0:
        raise ConfigError(f"model.window.history_s={history_s!r}: a duration in seconds must be positive")
    history = max(1, int(round(history_s * fs / stride)))   # the span seen, in steps of the stride as converted
    return {"train_step": train, "val_step": val, "eval_step": evaluate, "history": history, "history_stride": stride}
