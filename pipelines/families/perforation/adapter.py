"""The perforation family's entry: store (simulate / open), fold data, SVM, force-ratio rule or
Lightning classifier, per-level evaluation, false alarms on event-free recordings, Table I and the
comparison with the rule."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import pandas as pd
import torch
from hydra.utils import get_class, instantiate
from omegaconf import DictConfig, OmegaConf
from sklearn.metrics import balanced_accuracy_score

from core.errors import ConfigError, UnknownNameError
from datasets.perforation.datamodule import PerforationDataModule, RiskTaskSpec
from datasets.perforation.frontend import FEATURES, FrontEndParams, feature_columns
from datasets.perforation.labels import EVENT_FREE
from datasets.perforation.physics import FilmParams
from datasets.perforation.rates import task_durations, task_sample_rate
from datasets.store.reader import RecordingStore
from models.perforation.force_ratio import ForceRatioRule
from models.perforation.risk_svm import RiskSVM
from pipelines.families.base import Family, FoldEvaluation
from pipelines.families.perforation.exploration import exploration_study
from pipelines.families.perforation.false_alarms import false_alarm_metrics
from pipelines.families.perforation.plots import plot_risk_timeline
from pipelines.families.perforation.tables import LEVEL_NAMES, perforation_tables_from_runs, write_table1
from pipelines.metrics.classification import per_class_metrics
from pipelines.plots import plot_confusion
from pipelines.protocols import Fold


def task_spec(cfg: DictConfig, sample_rate_hz: float) -> RiskTaskSpec:
    """Labels, steps and the model's window; the steps (``dataset.sampling.*_s``) and the window
    (``model.window.history_s`` / ``stride_s``) are in seconds, converted at ``sample_rate_hz``
    (the store's: ``datasets.perforation.rates``)."""
    sampling = OmegaConf.to_container(cfg.dataset.sampling, resolve=True)
    window = OmegaConf.to_container(cfg.model.window, resolve=True) if cfg.model.get("window") is not None else {}
    n = task_durations(sampling, window, sample_rate_hz)
    return RiskTaskSpec(alpha_1=float(cfg.dataset.label.alpha_1), alpha_2=float(cfg.dataset.label.alpha_2), **n)


def front_end_params(cfg: DictConfig, sample_rate_hz: float) -> FrontEndParams:
    fe = OmegaConf.to_container(cfg.dataset.front_end, resolve=True)
    fe.pop("fit_impedance", None)
    fe.pop("fit_scale", None)
    fe.pop("fit_rest_plane", None)
    fe.pop("contact_force_N", None)
    return FrontEndParams.from_dict({**fe, "sample_rate_hz": float(sample_rate_hz)})


def prediction_frame(preds: list[dict[str, Any]], rec_ids: list[str], t_offset: int = 0) -> pd.DataFrame:
    """Predictions (estimator dicts or Lightning batches) -> recording_id, t (sample), y, pred."""
    def arr(p, k):
        v = p[k]
        return v.cpu().numpy() if isinstance(v, torch.Tensor) else np.asarray(v)

    cat = {k: np.concatenate([arr(p, k) for p in preds]) for k in ("pred", "y", "rec", "t")}
    return pd.DataFrame({"recording_id": np.asarray(rec_ids)[cat["rec"]], "t": cat["t"] - t_offset,
                         "y": cat["y"].astype(int), "pred": cat["pred"].astype(int)})


def _test_predictions(dm: PerforationDataModule, predict: Callable[[np.ndarray, np.ndarray], np.ndarray]) -> list[dict[str, Any]]:
    """Predictions ``predict(X, rec)`` of every test sample (event-free recordings included, y =
    ``EVENT_FREE``; ``rec`` the sample's index into ``dm.ids["test"]``): offline features, and (when
    training used smoothed features) forward-filter ("online") features too."""
    out = []
    for online in (False, True) if dm.train_features == "smoother" else (False,):
        X, y, rec, t = dm.arrays("test", online=online, include_event_free=True)
        out.append({"pred": predict(X, rec), "y": y, "rec": rec, "t": t, "online": online})
    return out


def _fold_meta(dm: PerforationDataModule) -> dict[str, Any]:
    return {"front_end": dm.front_end.as_dict(), "task": dm.spec.as_dict(), "train_features": dm.train_features}


class SVMFoldEstimator:
    """The SVM as a ``FoldEstimator``: fits on the fold's training samples (every
    ``dataset.sampling.train_step_s``: libsvm's cost grows with the square of the sample count and
    1 kHz neighbours are nearly identical), predicts every test sample, saves with its front end.

    With a ``grid`` ({"C": [...], "gamma": [...]}) every combination is fitted on the training
    demonstrations and the one with the best balanced accuracy on the fold's *validation*
    demonstrations is kept (never the test ones); the scores are in ``svm.meta["grid"]``."""

    checkpoint_name = "best.skops"   # skops, default trusted types only (models/perforation/risk_svm.py)

    def __init__(self, svm: RiskSVM, grid: dict[str, list] | None = None, features: list[str] | None = None) -> None:
        """``features``: the front-end feature names the SVM reads (None: the paper's six)."""
        self.svm = svm
        self.svm.columns = feature_columns(None if features is None else [str(f) for f in features])
        self.grid = {k: list(v) for k, v in (grid or {}).items()}
        unknown = set(self.grid) - {"C", "gamma"}
        if unknown:
            raise UnknownNameError(f"the SVM grid takes C and gamma, got {sorted(unknown)}")

    def fit_fold(self, dm: PerforationDataModule) -> None:
        X, y, _, _ = dm.arrays("train")
        scores = []
        if self.grid:
            if not dm.ids["val"]:
                raise ConfigError("an SVM grid needs validation demonstrations (protocol.val_fraction > 0)")
            Xv, yv, _, _ = dm.arrays("val")
            best = None
            for C in self.grid.get("C", [self.svm.C]):
                for gamma in self.grid.get("gamma", [self.svm.gamma]):
                    cand = RiskSVM(C, gamma, self.svm.class_weight, self.svm.cache_size_mb, self.svm.max_iter, self.svm.columns).fit(X, y)
                    score = float(balanced_accuracy_score(yv, cand.predict(Xv)))
                    scores.append({"C": float(C), "gamma": gamma, "val_balanced_accuracy": score})
                    if best is None or score > best[0]:
                        best = (score, cand)
            self.svm = best[1]
        else:
            self.svm.fit(X, y)
        self.svm.meta = {**_fold_meta(dm), "grid": scores}

    def predict_fold(self, dm: PerforationDataModule) -> list[dict[str, Any]]:
        return _test_predictions(dm, lambda X, _: self.svm.predict(X))

    def save(self, path: str | Path) -> Path:
        return self.svm.save(path)

    @classmethod
    def load(cls, path: str | Path) -> "SVMFoldEstimator":
        svm = RiskSVM.load(path)   # its own feature columns (indices) travel with it
        return cls(svm, features=[FEATURES[c] for c in svm.columns])


class ForceRatioFoldEstimator:
    """The force-ratio rule as a ``FoldEstimator``: f_p_ref is the mean f_p of the fold's training
    demonstrations with a perforation (validation and test f_p are never read); it predicts from the
    f_hat column of the same features the classifiers see (smoothed offline, forward-filtered online).

    With ``rule.oracle`` (a ceiling, "oracle (not deployable)"), each test demonstration's thresholds
    scale with its own privileged state from the store manifest: its f_p (``f_p``; an event-free
    film's would-be tear force, its static force at its tear deflection) or the f_p its true
    ``stiffness_scale`` predicts through the log-log fit on the training films (``stiffness``)."""

    checkpoint_name = "best.json"

    def __init__(self, rule: ForceRatioRule) -> None:
        self.rule = rule

    def fit_fold(self, dm: PerforationDataModule) -> None:
        train = dm.perforated_ids("train")
        self.rule.fit([dm.recordings[rid].f_p for rid in train])
        if self.rule.oracle == "stiffness":
            self.rule.fit_stiffness([float(dm.manifest_row(r)["stiffness_scale"]) for r in train], [dm.recordings[r].f_p for r in train])
        self.rule.meta = _fold_meta(dm)

    def predict_fold(self, dm: PerforationDataModule) -> list[dict[str, Any]]:
        col = FEATURES.index("f_hat")
        if self.rule.oracle is None:
            return _test_predictions(dm, lambda X, _: self.rule.predict_force(X[:, col]))
        refs = np.array([self._reference(dm, rid) for rid in dm.ids["test"]])
        return _test_predictions(dm, lambda X, rec: self.rule.predict_force_with(X[:, col], refs[rec]))

    def _reference(self, dm: PerforationDataModule, rid: str) -> float:
        """The privileged f_p reference (N) of test recording ``rid`` (its own manifest row only)."""
        row = dm.manifest_row(rid)
        if self.rule.oracle == "stiffness":
            return self.rule.reference_for(stiffness_scale=_privileged(row, "stiffness_scale", rid))
        if dm.recordings[rid].perforated:
            return self.rule.reference_for(f_p=dm.recordings[rid].f_p)
        film = FilmParams(stiffness_scale=_privileged(row, "stiffness_scale", rid), x_perforation_mm=_privileged(row, "x_perforation_mm", rid))
        return self.rule.reference_for(f_p=film.static_force(film.x_perforation_mm))

    def save(self, path: str | Path) -> Path:
        return self.rule.save(path)

    @classmethod
    def load(cls, path: str | Path) -> "ForceRatioFoldEstimator":
        return cls(ForceRatioRule.load(path))


def _privileged(row: dict, key: str, rid: str) -> float:
    """A simulator-state column of the manifest that an oracle reads; a recording without it (a real
    one) has no oracle."""
    v = row.get(key)
    if v is None or not float(v) == float(v):
        raise UnknownNameError(f"recording {rid}: no '{key}' in the store manifest; the oracle rows need the simulator's film state")
    return float(v)


def _kept_samples(rec) -> int:
    """Samples of a recording outside its excluded attempts (all of them without exclusions)."""
    return len(rec.levels) if rec.keep is None else int(rec.keep.sum())


def model_columns(model_cfg: DictConfig) -> list[int]:
    """Front-end columns a classifier uses: those ``model.features`` names, else the paper's six."""
    names = model_cfg.get("features")
    return feature_columns(None if names is None else [str(f) for f in names])


class PerforationFamily(Family):
    """What the fold loop and evaluate.py need of the perforation family."""

    name = "perforation"
    exporter = "pipelines.families.perforation.export"
    benchmarks = "benchmarks.perforation"
    main_metrics = ("acc_level0", "acc_level1", "acc_level2", "accuracy", "balanced_accuracy", "macro_f1",
                    "online.acc_level0", "online.acc_level1", "online.acc_level2",
                    "false_alarm.share_recordings", "false_alarm.per_min", "online.false_alarm.share_recordings", "online.false_alarm.per_min")

    def datamodule(self, cfg: DictConfig, store: RecordingStore, fold: Fold) -> PerforationDataModule:
        """The fold's data at the store's sample rate (a ``dataset.sample_rate_hz`` that contradicts the
        store is refused: ``datasets.perforation.rates.task_sample_rate``)."""
        fs = task_sample_rate(cfg.dataset, store)
        return instantiate(cfg.datamodule)(store, list(fold.train), list(fold.val), list(fold.test), task_spec(cfg, fs), front_end_params(cfg, fs))

    def build_module(self, cfg: DictConfig, dm: PerforationDataModule):
        """``model.module``: a FoldEstimator (the SVM of ``model.estimator`` with ``model.grid``, or the
        force-ratio rule of ``model.rule``), built as it is, or a LightningModule, given what the
        fold's data decides (its feature columns, task and front end)."""
        m = cfg.model
        if m.get("module") is None:
            raise UnknownNameError(f"model '{m.name}' of the perforation family has no 'module' (a FoldEstimator or a LightningModule "
                                   "_target_, conf/model/perforation/)")
        if not issubclass(get_class(m.module._target_), L.LightningModule):
            return instantiate(m.module)   # it fits on the fold's datamodule
        cols = model_columns(m)
        module = instantiate(m.module, n_features=len(cols), columns=cols, n_classes=3, task=dm.spec.as_dict(), front_end=dm.front_end.as_dict())
        if dm.mean is not None:
            module.set_normalizer(dm.mean[cols], dm.std[cols])
        return module

    def evaluate(self, cfg: DictConfig, dm: PerforationDataModule, preds: list, out_dir: Path) -> FoldEvaluation:
        """Per-level metrics on the test recordings with a perforation, false alarms (``false_alarm.*``,
        level 2 on a recording that never perforates) on the event-free ones, each offline and with
        the forward filter ("online."), predictions.csv, confusion matrix and timelines."""
        rec_ids = dm.ids["test"]
        offset = dm.spec.window.span - 1
        offline = [p for p in preds if not p.get("online", False)]
        online = [p for p in preds if p.get("online", False)]
        table = prediction_frame(offline, rec_ids, 0 if "online" in preds[0] else offset)
        if online:
            on = prediction_frame(online, rec_ids)
            table = table.merge(on.rename(columns={"pred": "online_pred"})[["recording_id", "t", "online_pred"]], on=["recording_id", "t"], how="left")
        labelled, free = table[table["y"] != EVENT_FREE], table[table["y"] == EVENT_FREE]
        metrics: dict[str, float] = {}
        if len(labelled):
            metrics.update(per_class_metrics(labelled["y"].to_numpy(), labelled["pred"].to_numpy(), 3))
            if online:
                metrics.update(per_class_metrics(labelled["y"].to_numpy(), labelled["online_pred"].to_numpy(), 3, prefix="online."))
        fs = float(dm.front_end.sample_rate_hz)
        durations = {rid: _kept_samples(dm.recordings[rid]) / fs for rid in dm.event_free_ids("test")}
        gap = int(round(float(OmegaConf.select(cfg, "dataset.false_alarms.merge_gap_s", default=0.0)) * fs))  # samples
        metrics.update(false_alarm_metrics(free, "pred", durations, merge_gap_samples=gap))
        if online:
            metrics.update(false_alarm_metrics(free, "online_pred", durations, prefix="online.", merge_gap_samples=gap))
        metrics["n_samples"] = float(len(labelled))
        metrics["n_event_free_samples"] = float(len(free))
        # what the models fit on: the perforating training demonstrations (validation ones carved off; event-free never train)
        metrics["n_train_perforated"] = float(len(dm.perforated_ids("train")))
        metrics["n_val_perforated"] = float(len(dm.perforated_ids("val")))
        out_dir.mkdir(parents=True, exist_ok=True)
        plots = []
        if len(labelled):
            cm = np.array([[metrics[f"cm_{i}_{j}"] for j in range(3)] for i in range(3)])
            plots.append(plot_confusion(cm, LEVEL_NAMES, out_dir / "confusion.png", title=f"{cfg.name}: {out_dir.name}"))
        for rid in dm.perforated_ids("test")[: int(cfg.evaluation.n_plots)]:
            rows = table[table["recording_id"] == rid].sort_values("t")
            rec = dm.recordings[rid]
            t = rows["t"].to_numpy()
            force = dm.store.read(rid, "force")[: len(rec.levels)]
            plots.append(plot_risk_timeline(
                t / fs, force[t], rec.features[t, 0], rec.f_p, (dm.spec.alpha_1, dm.spec.alpha_2), rows["y"].to_numpy(),
                rows["pred"].to_numpy(), rec.features[t, 4], out_dir / f"timeline_{rid}.png", title=f"{cfg.name}: {rid} (before perforation)",
            ))
        return FoldEvaluation(metrics, {"predictions": table}, plots)

    def experiment_tables(self, cfg: DictConfig, folds: list[tuple[str, dict[str, float]]], out_dir: Path) -> list[Path]:
        paths = write_table1(folds, out_dir, cfg.name, features=str(OmegaConf.select(cfg, "dataset.features.train", default="smoother")))
        if any("online.n_level0" in m for _, m in folds):
            paths += write_table1(folds, out_dir, cfg.name, prefix="online.")
        return paths

    @property
    def reports(self) -> dict[str, Callable[[DictConfig], Any]]:
        return {"tables": perforation_tables_from_runs, "exploration": exploration_study}


FAMILY = PerforationFamily
