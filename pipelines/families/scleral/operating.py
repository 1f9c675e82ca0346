"""Fair operating points of the scleral predictors, from the per-fold prediction tables the fold loop
saved (``reports/<experiment>/<fold>/predictions.csv``, test; ``<fold>/validation/predictions.csv``,
the fold's validation recordings):

- the operating curve of every predictor: beta, beta_react and median lead against false alarms
  per minute over its decision threshold (probability for a network, mN for a force baseline),
  on the test recordings pooled over folds;
- the matched-rate point: per fold, the threshold whose false-alarm rate on the fold's VALIDATION
  recordings is at most the common target is applied to the fold's test recordings;
- per-user values (F1 at the model's own cut, beta_react at the matched point) for paired margins.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd

from core.errors import ConfigError, MissingFileError
from datasets.scleral.datamodule import WarningTaskSpec
from datasets.scleral.labels import force_magnitude
from datasets.store.reader import RecordingStore
from pipelines.families.scleral.evaluation import EventScoring, cut_for_rate, evaluate_predictions, operating_curve, score_cuts


@dataclasses.dataclass
class FoldPredictions:
    """The saved prediction tables of one fold: test, and validation when the fold had any."""

    fold: str
    test: pd.DataFrame
    val: pd.DataFrame | None


def load_fold_predictions(report_dir: Path, folds: list[str], store_ids: set[str] | None = None) -> list[FoldPredictions]:
    """The prediction tables of the named folds (the completed fold runs of the parent run behind the
    table) under an experiment's report folder, in the given order; nothing else on disk is read, so
    leftover folds of another size or protocol are not mixed in.

    Refused with the reason when a named fold saved no test table, or (``store_ids`` given) a table
    holds recording ids that are not in the store (predictions of another store, e.g. another size).
    """
    out = []
    for fold in folds:
        path = report_dir / fold / "predictions.csv"
        if not path.exists():
            raise MissingFileError(f"{path} not found: fold {fold!r} of the run behind the table saved no predictions there "
                                    f"(reports of another paths.root, or deleted?)")
        val = path.parent / "validation" / "predictions.csv"
        fp = FoldPredictions(fold, _read(path), _read(val) if val.exists() else None)
        if store_ids is not None:
            for name, table in (("test", fp.test), ("validation", fp.val)):
                if table is None:
                    continue
                alien = sorted(set(table["recording_id"].astype(str)) - store_ids)
                if alien:
                    raise ConfigError(f"{report_dir.name}/{fold} {name} predictions name {len(alien)} recordings that are not in the store, "
                                     f"e.g. {alien[:3]}: they were saved from another store (size?); rerun the experiment on this store")
        out.append(fp)
    return out


def _read(path: Path) -> pd.DataFrame:
    df = pd.read_csv(path)
    if "score" not in df:  # a table saved before scores were: the probability is the score
        df["score"] = df["prob"]
    return df


def eval_step_of(table: pd.DataFrame) -> int:
    """Samples between a table's evaluated windows (the predictor's emission period)."""
    steps = table.groupby("recording_id")["t"].diff().dropna()
    return int(steps.median()) if len(steps) else 1


class MagnitudeCache:
    """|F| (T,) of a store's recordings, read once."""

    def __init__(self, store: RecordingStore) -> None:
        self.store, self._m = store, {}

    def __call__(self, ids) -> dict[str, np.ndarray]:
        for rid in ids:
            if rid not in self._m:
                self._m[rid] = force_magnitude(self.store.read(rid, "force"))
        return {rid: self._m[rid] for rid in ids}


def _as_prob(table: pd.DataFrame, cut: float) -> pd.DataFrame:
    """The table with its decision at ``cut`` of the score in the ``prob`` column (prob > 0.5 <=> score > cut)."""
    t = table.copy()
    t["prob"] = np.where(t["score"].to_numpy() > cut, 1.0, 0.0)
    return t


def at_own_cut(table: pd.DataFrame) -> pd.DataFrame:
    """A fold's prediction table with its decision at the fold's own cut in ``prob`` (1 / 0): the
    ``cut`` column a network's evaluation saved (tuned on validation); 0.5 without one (a baseline's
    probability is already at its tuned level, tables saved before cuts were tuned)."""
    if "cut" not in table:
        return table
    t = table.copy()
    t["prob"] = (t["prob"].to_numpy() > t["cut"].to_numpy()).astype(float)
    return t


@dataclasses.dataclass
class OperatingResult:
    curve: pd.DataFrame                 # pooled test curve over cuts
    matched: dict[str, float]           # pooled test metrics at the validation-chosen cuts
    matched_per_user: dict[str, float]  # user -> beta_react at the matched point
    f1_per_user: dict[str, float]       # user -> F1 at the predictor's own cut (a network's tuned on validation)
    cuts: dict[str, float]              # fold -> chosen cut


def operating_point(folds: list[FoldPredictions], spec: WarningTaskSpec, scoring: EventScoring, mags: MagnitudeCache,
                    manifest: pd.DataFrame, target_fa_per_min: float, n_cuts: int) -> OperatingResult:
    """Curve, matched-rate point and per-user values of one experiment's folds."""
    test = pd.concat([f.test for f in folds], ignore_index=True)
    spec = dataclasses.replace(spec, eval_step=eval_step_of(test))
    curve = operating_curve(test, mags(test["recording_id"].unique()), spec, scoring, score_cuts(test["score"], n_cuts))
    cuts: dict[str, float] = {}
    decided = []
    for f in folds:
        if f.val is None or f.val.empty:
            continue
        vcurve = operating_curve(f.val, mags(f.val["recording_id"].unique()), spec, scoring, score_cuts(f.val["score"], n_cuts))
        cuts[f.fold] = cut_for_rate(vcurve, target_fa_per_min)
        decided.append(_as_prob(f.test, cuts[f.fold]))
    matched: dict[str, float] = {}
    per_user: dict[str, float] = {}
    if decided:
        table = pd.concat(decided, ignore_index=True)
        m, _ = evaluate_predictions(table, mags(table["recording_id"].unique()), spec, scoring, manifest)
        matched = {k: m[k] for k in ("beta", "beta_react", "warning_time_median_s", "false_alarms_per_min", "warning_share", "precision", "n_events")}
        per_user = {k.split(".", 1)[1]: v for k, v in m.items() if k.startswith("beta_react.")}
    own_decisions = pd.concat([at_own_cut(f.test) for f in folds], ignore_index=True)
    own, _ = evaluate_predictions(own_decisions, mags(own_decisions["recording_id"].unique()), spec, scoring, manifest)
    f1_user = {k.split(".", 1)[1]: v for k, v in own.items() if k.startswith("f1.")}
    return OperatingResult(curve, matched, per_user, f1_user, cuts)
