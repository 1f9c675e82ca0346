"""The scleral family's entry: store (simulate / open), DataModule, warning module, evaluation."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from omegaconf import DictConfig, OmegaConf

from datasets.scleral.datamodule import FEATURES, ScleralWarningDataModule, WarningTaskSpec, ms_to_samples
from datasets.scleral.generate import simulate_store
from datasets.store.reader import RecordingStore
from datasets.store.writer import atomic_write_text
from models.warning_module import WarningModule
from pipelines.families import FAMILIES
from pipelines.families.common import open_or_simulate
from pipelines.metrics.warning import EventCounts, classification_metrics, event_counts, hold_status, unsafe_events
from pipelines.plots import plot_warning_timeline
from pipelines.protocols import Fold


def simulate(cfg: DictConfig, progress: bool = True) -> Path:
    """Write the simulated store of ``cfg.size`` to ``cfg.dataset.store``."""
    size = cfg.dataset.sizes[cfg.size]
    return simulate_store(
        cfg.dataset.store, train_user=cfg.dataset.simulate.train_user, train_trials=int(size.train_trials),
        test_users=list(cfg.dataset.simulate.test_users), test_trials=int(size.test_trials),
        seed=int(cfg.dataset.simulate.seed), progress=progress,
    )


def build_module(cfg: DictConfig, spec: WarningTaskSpec) -> WarningModule:
    """The configured network inside a ``WarningModule``; task-derived sizes are injected."""
    net_kwargs = OmegaConf.to_container(cfg.model.net_kwargs, resolve=True) if cfg.model.get("net_kwargs") else {}
    net_kwargs.update(
        horizon_samples=spec.horizon, sample_rate_hz=spec.sample_rate_hz, step_s=spec.history.stride / spec.sample_rate_hz,
        threshold_mN=net_kwargs.get("threshold_mN", spec.threshold_mN), fraction=net_kwargs.get("fraction", spec.fraction),
    )
    return WarningModule(
        net=cfg.model.net, net_kwargs=net_kwargs, n_features=len(FEATURES), lr=float(cfg.model.lr),
        weight_decay=float(cfg.model.weight_decay), pos_weight=cfg.model.pos_weight, task=spec.as_dict(),
    )


def collect_predictions(preds: list[dict[str, torch.Tensor]], rec_ids: list[str]) -> pd.DataFrame:
    """Lightning ``predict`` outputs -> one row per evaluated window (recording_id, t, prob, y)."""
    cat = {k: torch.cat([p[k] for p in preds]).cpu().numpy() for k in ("prob", "y", "rec", "t")}
    return pd.DataFrame({"recording_id": np.array(rec_ids)[cat["rec"]], "t": cat["t"], "prob": cat["prob"], "y": cat["y"].astype(int)})


def evaluate_predictions(
    table: pd.DataFrame, magnitudes: dict[str, np.ndarray], spec: WarningTaskSpec, merge_gap: int, manifest: pd.DataFrame,
    cut: float = 0.5,
) -> tuple[dict[str, float], dict[str, dict[str, Any]]]:
    """Pooled and per-user warning metrics of a prediction table; per-recording streams for plots."""
    users = manifest.set_index("recording_id")["user"].astype(str)
    per_user: dict[str, EventCounts] = {}
    streams: dict[str, dict[str, Any]] = {}
    total = EventCounts()
    for rid, rows in table.groupby("recording_id", sort=True):
        mag = magnitudes[rid]
        ends = rows["t"].to_numpy()
        lo, hi = int(ends.min()), min(len(mag), int(ends.max()) + spec.eval_step)
        warn = hold_status(len(mag), ends, rows["prob"].to_numpy() > cut)[lo:hi]
        prob = np.interp(np.arange(lo, hi), ends, rows["prob"].to_numpy())
        counts = event_counts(mag[lo:hi], warn, spec.sample_rate_hz, spec.threshold_mN, spec.horizon, merge_gap)
        total = total + counts
        per_user[users[rid]] = per_user.get(users[rid], EventCounts()) + counts
        streams[rid] = {"lo": lo, "hi": hi, "warning": warn, "prob": prob, "magnitude": mag[lo:hi]}
    metrics = total.summary()
    metrics.update(classification_metrics(table["y"].to_numpy(), table["prob"].to_numpy(), cut))
    metrics["n_windows"] = float(len(table))
    for user, counts in sorted(per_user.items()):
        s = counts.summary()
        for key in ("alpha", "beta", "warning_time_median_s", "false_alarms_per_min"):
            metrics[f"{key}.{user}"] = s[key]
    return metrics, streams


@FAMILIES.register("scleral")
class ScleralFamily:
    """What the fold loop needs of the scleral family."""

    name = "scleral"
    main_metrics = ("beta", "warning_time_median_s", "false_alarms_per_min", "precision", "recall", "f1", "auroc", "alpha", "n_events")

    def simulate(self, cfg: DictConfig) -> Path:
        return simulate(cfg)

    def ensure_store(self, cfg: DictConfig) -> RecordingStore:
        return open_or_simulate(cfg, simulate)

    def task_spec(self, cfg: DictConfig) -> WarningTaskSpec:
        return WarningTaskSpec.from_config(cfg.dataset)

    def datamodule(self, cfg: DictConfig, store: RecordingStore, fold: Fold) -> ScleralWarningDataModule:
        ld = cfg.dataset.loader
        return ScleralWarningDataModule(
            store, list(fold.train), list(fold.val), list(fold.test), self.task_spec(cfg),
            batch_size=int(ld.batch_size), shuffle=bool(ld.shuffle), num_workers=int(ld.num_workers),
            eval_batch_size=int(ld.eval_batch_size),
        )

    def build_module(self, cfg: DictConfig, dm: ScleralWarningDataModule) -> WarningModule:
        module = build_module(cfg, dm.spec)
        if dm.mean is not None:
            module.set_normalizer(dm.mean, dm.std)
        return module

    def evaluate(self, cfg: DictConfig, dm: ScleralWarningDataModule, preds: list, out_dir: Path) -> tuple[dict[str, float], list[Path]]:
        spec = dm.spec
        rec_ids = dm.ids["test"]
        table = collect_predictions(preds, rec_ids)
        mags = {rid: dm.magnitude(rid) for rid in rec_ids}
        merge_gap = ms_to_samples(cfg.dataset.events.merge_gap_ms, spec.sample_rate_hz)
        metrics, streams = evaluate_predictions(table, mags, spec, merge_gap, dm.store.manifest)
        out_dir.mkdir(parents=True, exist_ok=True)
        pred_path = out_dir / "predictions.csv"
        atomic_write_text(pred_path, table.to_csv(index=False))
        artifacts = [pred_path]
        for rid in rec_ids[: int(cfg.evaluation.n_plots)]:
            s = streams[rid]
            t = np.arange(s["lo"], s["hi"]) / spec.sample_rate_hz
            events = unsafe_events(s["magnitude"], spec.threshold_mN, merge_gap)
            artifacts.append(
                plot_warning_timeline(
                    t, s["magnitude"], s["warning"], spec.threshold_mN, events, out_dir / f"timeline_{rid}.png",
                    title=f"{cfg.name}: {rid}", prob=s["prob"],
                )
            )
        return metrics, artifacts

    @property
    def reports(self) -> dict:
        from pipelines.reports import evaluate_checkpoint, replay_study, tables_from_runs

        return {"tables": tables_from_runs, "replay": replay_study, "checkpoint": evaluate_checkpoint}
