"""Tables of the perforation family: the paper's Table I (per-fold accuracy per risk level with
counts) and the comparison of classifiers with the force-ratio rule (mean +- SD over folds, each
model's paired margin over the rule, the best row marked); false alarms on event-free recordings
(pooled over folds) in Table I's footnote and a column of the comparison."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from datasets.perforation.frontend import PAPER_FEATURES
from pipelines.families.perforation.false_alarms import false_alarm_note, pooled_false_alarms
from pipelines.metrics.classification import confusion_from_metrics
from pipelines.plots import plot_confusion
from pipelines.statistics import best_row, paired_margin
from pipelines.tables import aggregate, convergence_note, fold_convergence, mean_sd, write_table
from pipelines.tracking import completed_experiment_runs, fold_metrics, named_experiment, provenance_note, results_table, write_provenance

LEVELS = (0, 1, 2)
LEVEL_NAMES = ["level 0", "level 1", "level 2"]


def _cell(m: dict[str, float], c: int, prefix: str = "") -> str:
    n, k = m.get(f"{prefix}n_level{c}", 0.0), m.get(f"{prefix}correct_level{c}", 0.0)
    return f"{100 * k / n:.1f}% ({int(k)}/{int(n)})" if n else "-"


def table1_frame(folds: list[tuple[str, dict[str, float]]], prefix: str = "") -> pd.DataFrame:
    """One row per fold ('No.' 1..k) and the 'Ave.' row: the mean of the folds' percentages, as in
    the paper (levels missing from a fold's test set are left out of its average); with event-free
    test recordings a column of them with a level-2 alarm (per fold, pooled in the 'Ave.' row)."""
    rows = [{"No.": str(i + 1), **{f"Risk level {c}": _cell(m, c, prefix) for c in LEVELS}} for i, (_, m) in enumerate(folds)]
    ave = {"No.": "Ave."}
    for c in LEVELS:
        vals = [m[f"{prefix}acc_level{c}"] for _, m in folds if m.get(f"{prefix}n_level{c}", 0) > 0]
        ave[f"Risk level {c}"] = f"{100 * np.mean(vals):.1f}%" if vals else "-"
    key = f"{prefix}false_alarm."
    if any(m.get(key + "n_recordings", 0) > 0 for _, m in folds):
        col = "False alarms (event-free)"
        for row, (_, m) in zip(rows, folds, strict=True):
            n = m.get(key + "n_recordings", 0)
            row[col] = f"{int(m[key + 'n_alarmed'])}/{int(n)}" if n else "-"
        pooled = pooled_false_alarms([m for _, m in folds], prefix)
        ave[col] = f"{int(pooled['n_alarmed'])}/{int(pooled['n_recordings'])} (pooled)"
    rows.append(ave)
    return pd.DataFrame(rows)


def training_note(folds: list[tuple[str, dict[str, float]]]) -> str:
    """The footnote sentence on what each fold's models fit on: the training recordings less the
    validation ones the protocol carves off, and of those the perforating ones (event-free recordings
    never train); empty when the folds did not log the counts."""
    ms = [m for _, m in folds if "n_train_perforated" in m]
    if not ms:
        return ""

    def span(key: str) -> str:
        lo, hi = int(min(m.get(key, 0) for m in ms)), int(max(m.get(key, 0) for m in ms))
        return str(lo) if lo == hi else f"{lo}-{hi}"

    return (f"Per fold, {span('n_val_recordings')} of the {span('n_train_recordings_all')} recordings outside the test fold are carved off for validation "
            f"(model selection: early stopping, the SVM's C / gamma grid, the 'val' metrics), so the SVM, the networks and the force-ratio "
            f"rule fit on {span('n_train_perforated')} perforating demonstrations (event-free ones never train; validation holds "
            f"{span('n_val_perforated')} perforating).")


def _with_total(folds: list[tuple[str, dict[str, float]]]) -> list[tuple[str, dict[str, float]]]:
    return [(f, {**m, "n_train_recordings_all": m.get("n_train_recordings", 0) + m.get("n_val_recordings", 0)}) for f, m in folds]


def write_table1(folds: list[tuple[str, dict[str, float]]], out_dir: Path, name: str, prefix: str = "", note: str = "",
                 features: str = "smoother") -> list[Path]:
    """Table I (md / csv / tex) and the confusion matrix summed over folds. ``features``: what the
    un-prefixed metrics were computed on (``dataset.features.train``): smoother (the paper's offline
    features) or filter (forward-filter features throughout, e.g. the online experiment)."""
    if prefix:
        kind = "online detector (forward filter)"
    elif features == "filter":
        kind = "forward-filter features (what the online detector computes)"
    else:
        kind = "offline features (Kalman smoother), as the paper"
    stem = out_dir / (f"table1_{'online_' if prefix else ''}cross_validation")
    footnote = ("accuracy per risk level: correct / samples of that level in the test demonstrations of the fold. "
                + " ".join(x for x in (false_alarm_note([m for _, m in folds], prefix), training_note(_with_total(folds)), note) if x))
    paths = write_table(table1_frame(folds, prefix), stem, title=f"Table I ({name}): results of cross validation, {kind}", footnote=footnote)
    cm = sum(confusion_from_metrics(m, 3, prefix) for _, m in folds)
    paths.append(plot_confusion(cm, LEVEL_NAMES, out_dir / f"confusion_{'online_' if prefix else ''}all_folds.png",
                                title=f"{name}: all folds, {kind}"))
    return paths


COMPARISON = (("acc_level0", 1), ("acc_level1", 1), ("acc_level2", 1), ("balanced_accuracy", 1), ("macro_f1", 3))
MARGIN_METRICS = (("balanced_accuracy", "bal. acc."), ("acc_level1", "level-1 acc."))


def comparison_row(name: str, model: str, features: str, folds: list[dict[str, float]]) -> dict[str, str]:
    """Mean +- SD over folds of the per-level accuracies (%), balanced accuracy (%) and macro F1,
    and the validation balanced accuracy (%) when the fold loop's validation pass logged it."""
    agg = aggregate(folds)
    row = {"experiment": name, "model": model, "trained on": features, "folds": str(len(folds))}
    for prefix, label in (("", ""), ("online.", "online "), ("val/", "val ")):
        for key, digits in COMPARISON:
            if prefix == "val/" and key != "balanced_accuracy":
                continue
            scale = 100.0 if key != "macro_f1" else 1.0
            mean, sd = agg.get(f"{prefix}{key}.mean"), agg.get(f"{prefix}{key}.sd")
            if mean is None:
                continue
            row[f"{label}{key}"] = mean_sd(scale * mean, None if sd is None else scale * sd, digits)
    for prefix, label in (("", ""), ("online.", "online ")):
        fa = pooled_false_alarms(folds, prefix)
        if fa is not None:
            row[f"{label}false alarms (event-free rec.)"] = f"{int(fa['n_alarmed'])}/{int(fa['n_recordings'])}, {fa['per_min']:.2f}/min"
    return row


def level1_share(folds: list[dict[str, float]]) -> float:
    """Share of level-1 samples among all evaluated samples over the folds' test demonstrations (each
    demonstration is tested once, so this is the share in the whole store)."""
    n1 = sum(m.get("n_level1", 0.0) for m in folds)
    n = sum(m.get("n_level0", 0.0) + m.get("n_level1", 0.0) + m.get("n_level2", 0.0) for m in folds)
    return n1 / n if n else float("nan")


def _by_fold(folds: list[tuple[str, dict[str, float]]], key: str) -> dict[str, float]:
    return {name: m[key] for name, m in folds if key in m}


def comparison_frame(experiments: list[tuple[str, str, str, list[tuple[str, dict[str, float]]]]], baseline: str | None,
                     paper_level1_share: float | None = None, oracles: list[str] | tuple[str, ...] = ()) -> tuple[pd.DataFrame, str]:
    """The classifier comparison with the baseline's margin columns, the best row marked, and its footnote.

    ``experiments``: (experiment, model, trained-on features, [(fold, metrics)]). Each model's margin
    over ``baseline`` (the force-ratio rule) is ``paired_margin`` over common folds of the same
    feature kind: a model trained on smoothed features against the rule on smoothed features, one
    trained on forward-filter features against the rule's forward-filter ("online.") metrics. The
    best row (``best_row`` over the mean balanced accuracy of each row's own features) is marked in
    the 'best' column. ``oracles``: ceiling rows (privileged simulator state), labelled
    "oracle (not deployable)", never the best row; the footnote gives each one's headroom over the
    baseline (ceiling minus baseline, balanced accuracy)."""
    base = next((folds for name, _, _, folds in experiments if name == baseline), None)
    rows, primary = [], {}
    for name, model, features, folds in experiments:
        row = comparison_row(name, model, features, [m for _, m in folds])
        if name in oracles:
            row["model"] = f"{model}: oracle (not deployable)"
        score = float(np.mean([m["balanced_accuracy"] for _, m in folds if "balanced_accuracy" in m])) if folds else float("nan")
        if name not in oracles:
            primary[name] = score
        for key, label in MARGIN_METRICS:
            col = f"margin {label} vs {baseline} (pp)"
            if base is None or name == baseline:
                row[col] = "-"
                continue
            base_key = f"online.{key}" if features == "filter" else key
            mg = paired_margin({f: 100 * v for f, v in _by_fold(folds, key).items()}, {f: 100 * v for f, v in _by_fold(base, base_key).items()})
            row[col] = mg.describe(1)
        rows.append(row)
    best = best_row(primary)
    for row in rows:
        row["best"] = "**best**" if row["experiment"] == best else ""
    df = pd.DataFrame(rows).fillna("-")
    notes = ["accuracy per risk level and balanced accuracy in %, mean ± SD over folds; 'online' columns: a model trained on smoothed "
             "features run on forward-filter features, as the online detector computes them (a model trained on forward-filter features "
             "is its own online evaluation); 'val' columns: the fold's validation demonstrations (model selection only); 'false alarms': "
             "event-free test recordings with a level 2 / all event-free test recordings, and alarm onsets per minute on them, "
             "pooled over folds (absent when no recording is event-free)."]
    if base is not None:
        notes.append(f"Margins: model minus the force-ratio rule ({baseline}: f_hat against alpha_1 / alpha_2 x the mean f_p of the fold's "
                     "training demonstrations) in percentage points, mean ± SD of the per-fold differences, paired t-test over folds; "
                     "a filter-trained model is compared with the rule on forward-filter features.")
        if best == baseline:
            notes.append(f"The baseline {baseline} has the best balanced accuracy: no classifier beats the force-ratio rule.")
        elif best is not None:
            notes.append(f"Best balanced accuracy: {best}.")
        for name, _, _, folds in experiments:
            if name in oracles and folds:
                mg = paired_margin({f: 100 * v for f, v in _by_fold(folds, "balanced_accuracy").items()},
                                   {f: 100 * v for f, v in _by_fold(base, "balanced_accuracy").items()})
                notes.append(f"Headroom of the ceiling {name} over the baseline (oracle minus {baseline}, balanced accuracy, pp): "
                             f"{mg.describe(1)}; a deployable model can gain at most about this much.")
    first = next((folds for _, _, _, folds in experiments if folds), [])
    if training_note(_with_total(first)):
        notes.append(training_note(_with_total(first)))
    all_folds = [m for _, _, _, folds in experiments[:1] for _, m in folds]
    share = level1_share(all_folds)
    if share == share:
        paper = f" (the paper's Table I implies about {100 * paper_level1_share:.2f} %)" if paper_level1_share else ""
        notes.append(f"Level-1 samples are {100 * share:.2f} % of all evaluated samples{paper}.")
    return df, " ".join(notes)


def perforation_tables_from_runs(cfg) -> pd.DataFrame:
    """Table I of each listed experiment and the classifier comparison with the force-ratio rule's
    margins, from completed mlflow runs (no retraining): of the experiments in ``tables.experiments``
    (all completed ones when null), or of the one experiment ``name=<experiment>`` names (any name;
    written to its report folder)."""
    cfg, only = named_experiment(cfg)
    _, experiments = completed_experiment_runs(cfg)
    tidy = results_table(cfg, experiments)
    out = Path(cfg.paths.report_dir)
    write_provenance(experiments, out)
    collected = []
    paper_share = cfg.dataset.get("paper_level1_share")
    for exp in experiments:
        name, run = exp.name, exp.parent   # the parent run: the parameters the rows are labelled by
        folds = fold_metrics(tidy, name)
        if not folds:
            continue
        share = level1_share([m for _, m in folds])
        note = f"Level-1 samples: {100 * share:.2f} % of all (paper's Table I: about {100 * float(paper_share or 0):.2f} %)."
        folder = out if only else out / name
        write_table1(folds, folder, name, note=note, features=str(run.data.params.get("dataset.features.train", "smoother")))
        if any("online.n_level0" in m for _, m in folds):
            write_table1(folds, folder, name, prefix="online.", note=note)
        model = run.data.tags.get("surgforce.model", "?")
        subset = run.data.params.get("model.features")
        if subset not in (None, "None", "null", ""):
            model = f"{model} on {subset}"
        elif not any(k.startswith("model.rule") for k in run.data.params):   # a classifier on the default features (a rule reads f_hat)
            model = f"{model} on the paper's {', '.join(PAPER_FEATURES)}"
        collected.append((name, model, run.data.params.get("dataset.features.train", "?"), folds))
    df, footnote = comparison_frame(collected, cfg.dataset.get("baseline_experiment"), None if paper_share is None else float(paper_share),
                                    list(cfg.dataset.get("oracle_experiments") or []))
    footnote += (" The GRU's levels are argmax(log p + offsets), the offsets chosen for the best balanced accuracy on each fold's "
                 "validation recordings. " + convergence_note({n: fold_convergence(f) for n, _, _, f in collected}) + " "
                 + provenance_note(experiments, out))
    write_table(df, out / "model_comparison", title="Perforation-risk classifiers and the force-ratio rule, 4-fold cross-validation over demonstrations",
                footnote=footnote.strip())
    return df
