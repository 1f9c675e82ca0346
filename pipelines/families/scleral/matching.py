"""The alarm-rate-matched instantaneous threshold of the replay (condition C1m): the level of an
instantaneous |F| alarm that sounds as often as a predictor, both measured open loop on recordings
that no test user made (the training user's), so that an alpha difference between the predictor and
C1m is due to prediction, not to how often the alarm sounds."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from datasets.scleral.datamodule import ScleralWarningDataModule, WarningTaskSpec
from datasets.scleral.labels import force_magnitude
from datasets.store.reader import RecordingStore
from models.scleral.warning_module import WarningModule
from pipelines.metrics.warning import hold_status, unsafe_events


def alarms_per_min(warnings: list[np.ndarray], fs: float, merge_gap: int = 1) -> float:
    """Alarms per minute over boolean (T,) streams at ``fs`` Hz: warning runs, runs closer than
    ``merge_gap`` samples counted as one (a threshold chattering on sensor noise sounds as one alarm)."""
    n = sum(len(unsafe_events(np.asarray(w, float), 0.5, merge_gap)) for w in warnings)
    minutes = sum(len(w) for w in warnings) / fs / 60.0
    return n / minutes if minutes else float("nan")


def predictor_warnings(module: WarningModule, store: RecordingStore, ids: list[str]) -> list[np.ndarray]:
    """The predictor's warning streams (prob > 0.5) held at every sample of the store's stream, over the
    evaluated span of each recording (the store's rate must be the checkpoint's: ``ScleralWarningDataModule.setup``)."""
    spec = WarningTaskSpec.from_dict(module.hparams.task)
    dm = ScleralWarningDataModule(store, [], [], ids, spec)
    dm.setup()
    ends, warn, rec = [], [], []
    with torch.inference_mode():
        for i, b in enumerate(dm.predict_dataloader()):
            out = module.predict_step(b, i)
            ends.append(out["t"].numpy()), warn.append(out["prob"].numpy() > 0.5), rec.append(out["rec"].numpy())
    ends_a, warn_a, rec_a = np.concatenate(ends), np.concatenate(warn), np.concatenate(rec)
    streams = []
    for j, rid in enumerate(ids):
        sel = rec_a == j
        if not sel.any():
            continue
        e = ends_a[sel]
        n = len(store.read(rid, "force"))
        lo, hi = int(e.min()), min(n, int(e.max()) + spec.eval_step)
        streams.append(hold_status(n, e, warn_a[sel])[lo:hi])
    return streams


def match_alarm_rate(store: RecordingStore, ids: list[str], checkpoint: str | Path, levels_mN: list[float], merge_gap_ms: float) -> dict[str, float]:
    """The level of ``levels_mN`` whose instantaneous alarm (|F| > level at every sample, as
    in C1) has the alarm rate closest to the checkpoint's predictor on the recordings ``ids``
    (alarms closer than ``merge_gap_ms`` counted as one, for both)."""
    module = WarningModule.load_from_checkpoint(str(checkpoint), map_location="cpu").eval()
    fs = float(module.hparams.task["sample_rate_hz"])
    gap = max(1, int(round(merge_gap_ms / 1000.0 * fs)))
    target = alarms_per_min(predictor_warnings(module, store, ids), fs, gap)
    mags = [force_magnitude(store.read(rid, "force")) for rid in ids]
    rates = np.array([alarms_per_min([m > lv for m in mags], fs, gap) for lv in levels_mN])
    i = int(np.argmin(np.abs(rates - target)))
    return {"level_mN": float(levels_mN[i]), "threshold_alarms_per_min": float(rates[i]), "predictor_alarms_per_min": float(target)}
