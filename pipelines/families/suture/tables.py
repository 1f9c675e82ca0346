"""Tables of the suture family in the paper's shapes, from fold results (a just finished
experiment or the completed mlflow runs):

- Table 1: the proposed network's RMSE and Max-AE per skin x condition and over all test frames,
  beside the strongest trivial baseline's RMSE and the margin;
- Table 2: every method (proposed, comparison networks 1-3, the trivial baselines) x the test views
  of ``table_views`` and all views; the best row marked; each model's margin over the strongest
  baseline (lowest RMSE over all views) paired per test view (pipelines.statistics.paired_margin).

Values are the fold's (one holdout fold: unseen_view) or mean ± SD over the folds that have them
(leave_one_view_out: one view per fold)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd

from pipelines.families.suture.metrics import BASELINES, LABELS
from pipelines.families.suture.plots import plot_error_vs_view
from pipelines.statistics import best_row, paired_margin
from pipelines.tables import mean_sd, write_table
from pipelines.tracking import completed_experiment_runs

log = logging.getLogger(__name__)

CELLS = (("Skin1", 1), ("Skin1", 2), ("Skin2", 1), ("Skin2", 2))


def _vals(folds: list[dict[str, float]], key: str) -> list[float]:
    return [float(m[key]) for m in folds if key in m and m[key] == m[key]]


def _cell(folds: list[dict[str, float]], key: str, digits: int = 4) -> str:
    v = _vals(folds, key)
    return mean_sd(float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else None, digits) if v else "-"


def _mean(folds: list[dict[str, float]], key: str) -> float:
    v = _vals(folds, key)
    return float(np.mean(v)) if v else float("nan")


def methods_present(folds: list[dict[str, float]]) -> list[str]:
    return [m for m in LABELS if any(f"rmse_{m}" in f for f in folds)]


def per_view(folds: list[dict[str, float]], method: str, metric: str = "rmse") -> dict[int, float]:
    """view (deg) -> the method's metric on that view (mean over the folds that test it)."""
    views = sorted({int(k.rsplit(".v", 1)[1]) for f in folds for k in f if k.startswith(f"{metric}_{method}.v")})
    return {v: _mean(folds, f"{metric}_{method}.v{v}") for v in views}


def strongest_baseline(folds: list[dict[str, float]]) -> str | None:
    """The trivial baseline with the lowest RMSE over all test frames (mean over folds)."""
    return best_row({b: _mean(folds, f"rmse_{b}") for b in BASELINES if any(f"rmse_{b}" in f for f in folds)}, higher_is_better=False)


def table1(folds: list[dict[str, float]]) -> tuple[pd.DataFrame, str]:
    """Rows: skin x condition and all; the proposed network's RMSE / Max-AE, the strongest baseline's RMSE."""
    base = strongest_baseline(folds)
    rows = []
    for skin, cond in (*CELLS, (None, None)):
        sfx = f".{skin}.c{cond}" if skin else ""
        row = {"Soft object": skin or "All test dataset", "Condition": cond if cond else "",
               "RMSE (N)": _cell(folds, f"rmse_proposed{sfx}"), "Max-AE (N)": _cell(folds, f"maxae_proposed{sfx}")}
        if base:
            row[f"RMSE {base} (N)"] = _cell(folds, f"rmse_{base}{sfx}")
            d = _mean(folds, f"rmse_{base}{sfx}") - _mean(folds, f"rmse_proposed{sfx}")
            row["margin (N, + = proposed better)"] = f"{d:+.4f}" if d == d else "-"
        rows.append(row)
    note = f"strongest trivial baseline: {base} ({LABELS[base]})" if base else "no trivial baseline was run"
    return pd.DataFrame(rows), note


def table2(folds: list[dict[str, float]], table_views: list[int]) -> tuple[pd.DataFrame, str]:
    """Rows: method x (RMSE, Max-AE); columns: the table's views, all views, the margin over the
    strongest baseline (RMSE, paired per test view) and the best-row mark (lowest RMSE, all views)."""
    methods = methods_present(folds)
    base = strongest_baseline(folds)
    overall = {m: _mean(folds, f"rmse_{m}") for m in methods}
    best = best_row(overall, higher_is_better=False)
    tested = sorted({v for m in methods for v in per_view(folds, m)})
    views = [v for v in table_views if v in tested]
    rows = []
    for m in methods:
        margin = "-"
        if base and m != base and m not in BASELINES:
            margin = paired_margin(per_view(folds, m), per_view(folds, base), higher_is_better=False).describe(4, " N")
        for metric, label in (("rmse", "RMSE"), ("maxae", "Max-AE")):
            row = {"Model": LABELS[m] if metric == "rmse" else "", "": label}
            for v in views:
                row[f"{v}°"] = _cell(folds, f"{metric}_{m}.v{v}")
            row["All views"] = _cell(folds, f"{metric}_{m}")
            row[f"margin over {base} (RMSE)" if base else "margin"] = margin if metric == "rmse" else ""
            row["best"] = "◀ best" if (metric == "rmse" and m == best) else ""
            rows.append(row)
    if base is None:
        verdict = "No trivial baseline was run in this experiment."
    elif best in BASELINES:
        verdict = f"A trivial baseline wins: {LABELS[best]} has the lowest RMSE over all test views."
    else:
        m = paired_margin(per_view(folds, "proposed"), per_view(folds, base), higher_is_better=False) if "proposed" in methods else None
        verdict = (f"The best row is {LABELS[best]}; the proposed network beats the strongest baseline ({LABELS[base]}) by "
                   f"{m.describe(4, ' N')} in RMSE per test view." if m else f"The best row is {LABELS[best]}.")
    return pd.DataFrame(rows), verdict


TABLE2_NOTE = ("RMSE / Max-AE in N over the test frames of unseen views (all views: every test frame). Margin: the strongest baseline's "
               "RMSE minus the model's (positive = the model is better), mean ± SD over the {n} test views with a paired t-test "
               "over views (pipelines.statistics.paired_margin). Comparison network 2 is stage 1 of the proposed network (the "
               "encoder's own force output).")


def error_vs_view_points(folds: list[dict[str, float]], methods: list[str]) -> pd.DataFrame:
    """method, view_deg, distance_deg (from the nearest training view of its fold), rmse."""
    rows = []
    for m in methods:
        for v, r in per_view(folds, m).items():
            rows.append({"method": m, "view_deg": v, "distance_deg": _mean(folds, f"view_distance.v{v}"), "rmse": r})
    return pd.DataFrame(rows, columns=["method", "view_deg", "distance_deg", "rmse"])


def write_experiment_tables(name: str, results: list[tuple[str, dict[str, float]]], out_dir: Path, table_views: list[int]) -> list[Path]:
    """Tables 1 and 2 and the error-vs-view plot of one experiment's fold results."""
    folds = [dict(m) for _, m in results]
    if not methods_present(folds):
        return []
    paths: list[Path] = []
    if any("rmse_proposed" in f for f in folds):
        t1, note = table1(folds)
        paths += write_table(t1, out_dir / "table1_skins_conditions", title=f"Table 1 ({name}): the proposed network on unseen views",
                             footnote=f"RMSE / Max-AE in N over the test frames of each skin x condition. {note}; margin = its RMSE "
                                      f"minus the proposed network's.")
    t2, verdict = table2(folds, [int(v) for v in table_views])
    n_views = len(per_view(folds, methods_present(folds)[0]))
    paths += write_table(t2, out_dir / "table2_methods_views", title=f"Table 2 ({name}): methods x unseen views",
                         footnote=TABLE2_NOTE.format(n=n_views) + " " + verdict)
    points = error_vs_view_points(folds, methods_present(folds))
    if len(points):
        paths.append(plot_error_vs_view(points, out_dir / "error_vs_view.png", title=f"{name}: RMSE against view distance"))
    return paths


def suture_tables_from_runs(cfg) -> list[Path]:
    """Tables 1 and 2 again from the completed mlflow runs (no retraining)."""
    tracker, experiments = completed_experiment_runs(cfg)
    out = Path(cfg.paths.report_dir)
    paths: list[Path] = []
    for exp in experiments:
        results = [(c.data.tags.get("surgforce.fold", c.info.run_name), dict(c.data.metrics)) for c in exp.folds]
        written = write_experiment_tables(exp.name, results, out / exp.name, list(cfg.dataset.get("table_views", [90, 65, 55, 30])))
        if not written:
            log.warning("experiment %s has no suture method metrics: no table", exp.name)
        paths += written
    log.info("suture tables written to %s", out)
    return paths
