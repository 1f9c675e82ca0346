"""Tables of the perforation family: the paper's Table I (per-fold accuracy per risk level with
counts) and the comparison of classifiers (mean +- SD over folds)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.metrics.classification import confusion_from_metrics
from pipelines.plots import plot_confusion
from pipelines.tables import aggregate, mean_sd, write_table
from pipelines.tracking import completed_experiment_runs

LEVELS = (0, 1, 2)
LEVEL_NAMES = ["level 0", "level 1", "level 2"]


def _cell(m: dict[str, float], c: int, prefix: str = "") -> str:
    n, k = m.get(f"{prefix}n_level{c}", 0.0), m.get(f"{prefix}correct_level{c}", 0.0)
    return f"{100 * k / n:.1f}% ({int(k)}/{int(n)})" if n else "-"


def table1_frame(folds: list[tuple[str, dict[str, float]]], prefix: str = "") -> pd.DataFrame:
    """One row per fold ('No.' 1..k) and the 'Ave.' row: the mean of the folds' percentages, as in
    the paper (levels missing from a fold's test set are left out of its average)."""
    rows = [{"No.": str(i + 1), **{f"Risk level {c}": _cell(m, c, prefix) for c in LEVELS}} for i, (_, m) in enumerate(folds)]
    ave = {"No.": "Ave."}
    for c in LEVELS:
        vals = [m[f"{prefix}acc_level{c}"] for _, m in folds if m.get(f"{prefix}n_level{c}", 0) > 0]
        ave[f"Risk level {c}"] = f"{100 * np.mean(vals):.1f}%" if vals else "-"
    rows.append(ave)
    return pd.DataFrame(rows)


def write_table1(folds: list[tuple[str, dict[str, float]]], out_dir: Path, name: str, prefix: str = "", note: str = "") -> list[Path]:
    """Table I (md / csv / tex) and the confusion matrix summed over folds."""
    kind = "online detector (forward filter)" if prefix else "offline features (Kalman smoother), as the paper"
    stem = out_dir / (f"table1_{'online_' if prefix else ''}cross_validation")
    paths = write_table(table1_frame(folds, prefix), stem, title=f"Table I ({name}): results of cross validation, {kind}",
                        footnote="accuracy per risk level: correct / samples of that level in the test demonstrations of the fold. " + note)
    cm = sum(confusion_from_metrics(m, 3, prefix) for _, m in folds)
    paths.append(plot_confusion(cm, LEVEL_NAMES, out_dir / f"confusion_{'online_' if prefix else ''}all_folds.png",
                                title=f"{name}: all folds, {kind}"))
    return paths


COMPARISON = (("acc_level0", 1), ("acc_level1", 1), ("acc_level2", 1), ("balanced_accuracy", 1), ("macro_f1", 3))


def comparison_row(name: str, model: str, features: str, folds: list[dict[str, float]]) -> dict[str, str]:
    """Mean +- SD over folds of the per-level accuracies (%), balanced accuracy (%) and macro F1."""
    agg = aggregate(folds)
    row = {"experiment": name, "model": model, "trained on": features, "folds": str(len(folds))}
    for prefix, label in (("", ""), ("online.", "online ")):
        for key, digits in COMPARISON:
            scale = 100.0 if key != "macro_f1" else 1.0
            mean, sd = agg.get(f"{prefix}{key}.mean"), agg.get(f"{prefix}{key}.sd")
            if mean is None:
                continue
            row[f"{label}{key}"] = mean_sd(scale * mean, None if sd is None else scale * sd, digits)
    return row


def perforation_tables_from_runs(cfg) -> pd.DataFrame:
    """Table I of each listed experiment and the classifier comparison, from completed mlflow runs
    (no retraining)."""
    _, experiments = completed_experiment_runs(cfg)
    out = Path(cfg.paths.report_dir)
    rows = []
    for exp in experiments:
        name, run = exp.name, exp.parent
        folds = [(c.data.tags.get("surgforce.fold", c.info.run_name), dict(c.data.metrics)) for c in exp.folds]
        if not folds:
            continue
        write_table1(folds, out / name, name, note=f"from mlflow run {run.info.run_id}")
        if any("online.n_level0" in m for _, m in folds):
            write_table1(folds, out / name, name, prefix="online.", note=f"from mlflow run {run.info.run_id}")
        features = run.data.params.get("dataset.features.train", "?")
        rows.append(comparison_row(name, run.data.tags.get("surgforce.model", "?"), features, [m for _, m in folds]))
    df = pd.DataFrame(rows).fillna("-")
    write_table(df, out / "model_comparison", title="Perforation-risk classifiers, 4-fold cross-validation over demonstrations (mean ± SD over folds)",
                footnote="accuracy per risk level and balanced accuracy in %; "
                         "'online' columns: a model trained on smoothed features run on forward-filter features, as the online detector computes them "
                         "(a model trained on forward-filter features is its own online evaluation).")
    return df
