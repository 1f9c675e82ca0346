"""The alarm-rate-matched instantaneous threshold of the replay (condition C1m): the level of an
instantaneous |F| alarm that sounds as often as a predictor, both measured open loop on the
validation recordings of the predictor checkpoint's own fold (``checkpoint_validation_ids``: trials
the predictor was not trained on, made by no test user), so that an alpha difference between the
predictor and C1m is due to prediction, not to how often the alarm sounds."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from core.errors import ConfigError, MissingFileError, UnknownNameError
from datasets.scleral.datamodule import ScleralWarningDataModule, WarningTaskSpec
from datasets.scleral.labels import force_magnitude
from datasets.store.reader import RecordingStore
from models.checkpoint_io import load_lightning
from models.scleral.warning_module import WarningModule
from pipelines.metrics.warning import hold_status, unsafe_events


def checkpoint_validation_ids(checkpoint: str | Path, folds_dir: str | Path, store_ids: list[str] | None = None) -> tuple[list[str], str]:
    """The validation recording ids of the fold a checkpoint was trained in, and a description of them.

    The checkpoint path is ``<checkpoints>/<experiment>/<fold>/<file>.ckpt`` (the fold loop's layout); the
    fold assignment is ``<folds_dir>/<experiment>/folds.json`` (written by the fold loop: a list of
    {name, train, val, test}). Refused, with the reason, when the file or fold is missing, the fold has
    no validation recordings, or (``store_ids`` given) some ids are not in the store.
    """
    ckpt = Path(checkpoint)
    fold, experiment = ckpt.parent.name, ckpt.parent.parent.name
    path = Path(folds_dir) / experiment / "folds.json"
    if not path.exists():
        raise MissingFileError(f"{path} not found: the fold assignment of checkpoint {ckpt} (experiment {experiment}) is needed to "
                                "match C1m on the fold's validation recordings; run the experiment's training first")
    folds = {f["name"]: f for f in json.loads(path.read_text())}
    if fold not in folds:
        raise UnknownNameError(f"fold {fold!r} of checkpoint {ckpt} is not in {path} (folds: {sorted(folds)})")
    ids = [str(r) for r in folds[fold].get("val") or []]
    if not ids:
        raise ConfigError(f"fold {fold!r} of {experiment} has no validation recordings: C1m cannot be matched on trials the "
                         "predictor was not trained on (set the protocol's validation share > 0)")
    if store_ids is not None:
        missing = sorted(set(ids) - {str(r) for r in store_ids})
        if missing:
            raise ConfigError(f"{len(missing)} validation recordings of {experiment}/{fold} ({path}) are not in the store, e.g. "
                             f"{missing[:3]}: the checkpoint was trained on another store (size?)")
    return ids, f"{len(ids)} validation recordings of {experiment}/{fold}"


def alarms_per_min(warnings: list[np.ndarray], fs: float, merge_gap: int = 1) -> float:
    """Alarms per minute over boolean (T,) streams at ``fs`` Hz: warning runs, runs closer than
    ``merge_gap`` samples counted as one (a threshold chattering on sensor noise sounds as one alarm)."""
    n = sum(len(unsafe_events(np.asarray(w, float), 0.5, merge_gap)) for w in warnings)
    minutes = sum(len(w) for w in warnings) / fs / 60.0
    return n / minutes if minutes else float("nan")


def predictor_warnings(module: WarningModule, store: RecordingStore, ids: list[str]) -> list[np.ndarray]:
    """The predictor's warning streams (prob > its decision cut) held at every sample of the store's stream, over the
    evaluated span of each recording (the store's rate must be the checkpoint's: ``ScleralWarningDataModule.setup``)."""
    spec = WarningTaskSpec.from_dict(module.hparams.task)
    dm = ScleralWarningDataModule(store, [], [], ids, spec)
    dm.setup()
    ends, warn, rec = [], [], []
    cut = float(getattr(module, "decision_cut", 0.5))
    with torch.inference_mode():
        for i, b in enumerate(dm.predict_dataloader()):
            out = module.predict_step(b, i)
            ends.append(out["t"].numpy()), warn.append(out["prob"].numpy() > cut), rec.append(out["rec"].numpy())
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
    (alarms closer than ``merge_gap_ms`` counted as one, for both).

    Also how well the match is determined: ``rate_se_per_min``, the Poisson standard error of the
    predictor's rate (sqrt(alarms) / minutes), and ``level_lo_mN`` / ``level_hi_mN``, the lowest and
    highest level whose rate is within one such SE of the predictor's (a wide range: the recordings
    are too few to pin the level down)."""
    module = load_lightning(WarningModule, checkpoint).eval()
    fs = float(module.hparams.task["sample_rate_hz"])
    gap = max(1, int(round(merge_gap_ms / 1000.0 * fs)))
    streams = predictor_warnings(module, store, ids)
    target = alarms_per_min(streams, fs, gap)
    minutes = sum(len(w) for w in streams) / fs / 60.0
    se = float(np.sqrt(target * minutes) / minutes) if minutes else float("nan")
    mags = [force_magnitude(store.read(rid, "force")) for rid in ids]
    rates = np.array([alarms_per_min([m > lv for m in mags], fs, gap) for lv in levels_mN])
    i = int(np.argmin(np.abs(rates - target)))
    close = np.asarray(levels_mN, float)[np.abs(rates - target) <= max(se, abs(rates[i] - target))]
    return {"level_mN": float(levels_mN[i]), "threshold_alarms_per_min": float(rates[i]), "predictor_alarms_per_min": float(target),
            "rate_se_per_min": se, "level_lo_mN": float(close.min()), "level_hi_mN": float(close.max())}
