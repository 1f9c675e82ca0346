"""Tables of the palpation family in the shapes of the paper's Tables II (architectures), III
(ablation) and IV (unseen tissue, three-axis forces), from fold results: mean ± SD over folds (or
over recordings, Table IV) per task and tissue, with significance marks."""

from __future__ import annotations

import logging
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from datasets.palpation.scene import TASKS
from datasets.palpation.tissue import TISSUES
from pipelines.statistics import mark, paired_vs_reference, rm_anova
from pipelines.tables import mean_sd, write_table
from pipelines.tracking import completed_experiment_runs

log = logging.getLogger(__name__)

TASK_NAMES = {"right": "Right-hand palpation", "left": "Left-hand palpation", "bimanual": "Bimanual palpation"}
STATS_NOTE = ("Marks (*): p < 0.05 against the reference model in a paired t-test over folds, Bonferroni-corrected for the "
              "number of comparisons, run where the repeated-measures ANOVA (statsmodels AnovaRM, subjects = folds) of that "
              "cell is significant; no sphericity correction is applied.")


@dataclass
class FoldRun:
    variant: str
    fold: str
    metrics: dict[str, float]
    recordings: pd.DataFrame | None = None  # per-recording RMSE / R2 (recording_metrics.csv)


def _values(runs: list[FoldRun], key: str) -> pd.DataFrame:
    return pd.DataFrame([{"fold": r.fold, "variant": r.variant, "value": r.metrics[key]} for r in runs if key in r.metrics])


def best_variant(runs: list[FoldRun], key: str = "r2_fz") -> str:
    df = _values(runs, key)
    return str(df.groupby("variant")["value"].mean().idxmax())


def fold_table(runs: list[FoldRun], reference: str, axis: str = "fz", digits: int = 2) -> pd.DataFrame:
    """Rows (task, variant); columns RMSE and R² per tissue, 'mean ± SD' over folds with marks."""
    variants = list(dict.fromkeys(r.variant for r in runs))
    rows = []
    for task in TASKS:
        for v in variants:
            row = {"task": TASK_NAMES[task], "model": v}
            for metric in ("rmse", "r2"):
                for tissue in TISSUES:
                    key = f"{metric}_{axis}.{task}.{tissue}"
                    df = _values(runs, key)
                    if df.empty or v not in set(df["variant"]):
                        row[f"{metric.upper()} {tissue}"] = "-"
                        continue
                    vals = df[df["variant"] == v]["value"]
                    cell = mean_sd(float(vals.mean()), float(vals.std(ddof=1)) if len(vals) > 1 else None, digits)
                    if v != reference:
                        _, p_anova = rm_anova(df)
                        if p_anova == p_anova and p_anova < 0.05:
                            cmp = paired_vs_reference(df, reference).get(v)
                            cell += mark(cmp.p) if cmp else ""
                    row[f"{metric.upper()} {tissue}"] = cell
            rows.append(row)
    return pd.DataFrame(rows).rename(columns={c: c.replace("R2", "R²") for c in ["R2 " + t for t in TISSUES]})


def recording_table(runs: list[FoldRun], baseline: str, rows_spec: list[tuple[str, str, str]], digits: int = 2) -> pd.DataFrame:
    """Table IV: rows (label, variant, axis) per task; 'mean ± SD' over recordings; marks from paired
    t-tests by recording of each Fz row against ``baseline`` (Bonferroni over the compared rows)."""
    per = {}
    for r in runs:
        if r.recordings is not None:
            per.setdefault(r.variant, []).append(r.recordings)
    frames = {v: pd.concat(fs, ignore_index=True) for v, fs in per.items()}
    base = frames.get(baseline)
    compared = [v for _, v, a in rows_spec if a == "fz" and v != baseline and v in frames]
    out = []
    for task in TASKS:
        for label, variant, axis in rows_spec:
            if variant not in frames:
                continue
            f = frames[variant]
            f = f[(f["axis"] == axis) & (f["task"] == task)]
            row = {"task": TASK_NAMES[task], "prediction": label}
            for metric in ("rmse", "r2"):
                for tissue in TISSUES:
                    g = f[f["tissue"] == tissue]
                    if g.empty:
                        row[f"{metric.upper()} {tissue}"] = "-"
                        continue
                    vals = g[metric].dropna()
                    cell = mean_sd(float(vals.mean()), float(vals.std(ddof=1)) if len(vals) > 1 else None, digits)
                    if axis == "fz" and variant != baseline and base is not None:
                        b = base[(base["axis"] == "fz") & (base["task"] == task) & (base["tissue"] == tissue)]
                        pair = g.merge(b, on="recording_id", suffixes=("", "_base"))[[metric, f"{metric}_base"]].dropna()
                        if len(pair) >= 2 and not np.allclose(pair[metric], pair[f"{metric}_base"]):
                            from scipy import stats

                            p = stats.ttest_rel(pair[metric], pair[f"{metric}_base"]).pvalue * max(1, len(compared))
                            cell += mark(float(p))
                    row[f"{metric.upper()} {tissue}"] = cell
            out.append(row)
    return pd.DataFrame(out).rename(columns={c: c.replace("R2", "R²") for c in ["R2 " + t for t in TISSUES]})


TABLE4_ROWS = [("Fz baseline", "fz_baseline", "fz"), ("Fz unseen tissue", "fz_unseen_tissue", "fz"), ("Fz combined", "combined", "fz"),
               ("Fy combined", "combined", "fy"), ("Fx combined", "combined", "fx")]


def write_experiment_tables(name: str, runs: list[FoldRun], out_dir: Path) -> list[Path]:
    """The table this experiment reproduces, chosen by its variants."""
    variants = {r.variant for r in runs}
    if not variants or variants == {""}:
        return []
    if "fz_baseline" in variants:
        df = recording_table(runs, "fz_baseline", TABLE4_ROWS)
        return write_table(df, out_dir / "table4_unseen_tissue_three_axis",
                           title=f"Table IV ({name}): unseen tissue (leave one tissue out) and three-axis forces, mean ± SD over recordings",
                           footnote="Marks (*): p < 0.05 in a paired t-test by recording against 'Fz baseline' (5-fold, Fz only), "
                                    "Bonferroni-corrected over the compared rows.")
    if "all" in variants:
        df = fold_table(runs, "all")
        return write_table(df, out_dir / "table3_ablation", title=f"Table III ({name}): ablation, RMSE [N] and R² (mean ± SD over folds)",
                           footnote=STATS_NOTE.replace("the reference model", "'all' (every input)"))
    best = best_variant(runs)
    df = fold_table(runs, best)
    return write_table(df, out_dir / "table2_architectures", title=f"Table II ({name}): architectures, RMSE [N] and R² (mean ± SD over folds)",
                       footnote=STATS_NOTE.replace("the reference model", f"the overall best model ({best}, highest mean R² of Fz)"))


def local_runs(results: list[tuple[str, dict[str, float]]], report_dir: Path) -> list[FoldRun]:
    """Fold results of a just finished experiment (names 'variant/fold') with their recording metrics."""
    runs = []
    for name, metrics in results:
        variant, _, fold = name.rpartition("/")
        rec = report_dir / name / "recording_metrics.csv"
        runs.append(FoldRun(variant, fold or name, metrics, pd.read_csv(rec) if rec.exists() else None))
    return runs


def palpation_tables_from_runs(cfg) -> list[Path]:
    """Tables II-IV again from the completed mlflow runs (no retraining)."""
    tracker, experiments = completed_experiment_runs(cfg)
    out = Path(cfg.paths.report_dir)
    paths: list[Path] = []
    for exp in experiments:
        name = exp.name
        runs = []
        for c in exp.folds:
            fold_name = c.data.tags.get("surgforce.fold", c.info.run_name)
            variant, _, fold = fold_name.rpartition("/")
            rec = None
            if any(a.path == "recording_metrics.csv" for a in tracker.client.list_artifacts(c.info.run_id)):
                with tempfile.TemporaryDirectory() as tmp:  # a failing download is an error, not a missing file
                    rec = pd.read_csv(tracker.client.download_artifacts(c.info.run_id, "recording_metrics.csv", tmp))
            else:
                log.warning("run %s (%s) has no recording_metrics.csv: Table IV rows by recording leave it out", c.info.run_id, fold_name)
            runs.append(FoldRun(variant, fold, dict(c.data.metrics), rec))
        written = write_experiment_tables(name, runs, out / name)
        if not written:
            log.warning("experiment %s has no variants: no table shape to regenerate", name)
        paths += written
    log.info("palpation tables written to %s", out)
    return paths
