"""Tables of the suture family in the paper's shapes, from fold results (a just finished
experiment or the completed mlflow runs):

- Table 1: the proposed network's RMSE and Max-AE per skin x condition and over all test frames
  (mean over folds and pooled over the test frames of all folds), beside the strongest trivial
  baseline's RMSE and the margin;
- Table 2: every method (proposed, comparison networks 1-3, the trivial baselines) x the test views
  of ``table_views`` and all views (mean over folds and pooled); the best row marked; each model's
  margin over the strongest baseline paired per test view (pipelines.statistics.paired_margin).

Selection is honest: the best row and the strongest baseline are the lowest RMSE on the
validation sequences (``val/rmse_<method>``, carved from the training views), never on the test
views; without validation metrics nothing is selected, and each table says what it chose on.

Values are the fold's (one holdout fold: unseen_view) or mean ± SD over the folds that have them
(leave_one_view_out: one view per fold); pooled values are over all test frames of all folds
(RMSE from each fold's RMSE and frame count, exact; Max-AE the largest)."""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import OmegaConf

from core.errors import ConfigError
from pipelines.families.suture.metrics import BASELINES, LABELS, pooled_rmse
from pipelines.families.suture.plots import plot_error_vs_view
from pipelines.statistics import best_row, paired_margin
from pipelines.tables import convergence_note, fold_convergence, mean_sd, write_table
from pipelines.tracking import completed_experiment_runs, joined_experiments, joined_fold_metrics, named_experiment, results_table, write_provenance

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


SELECTION = "validation RMSE"   # what the best row and the strongest baseline are chosen on
VAL = "val/"


def selection_values(folds: list[dict[str, float]], methods: list[str] | tuple[str, ...]) -> dict[str, float]:
    """method -> its validation RMSE (mean over folds; NaN when it has none): what is selected on."""
    return {m: _mean(folds, f"{VAL}rmse_{m}") for m in methods if any(f"rmse_{m}" in f for f in folds)}


def strongest_baseline(folds: list[dict[str, float]]) -> str | None:
    """The trivial baseline with the lowest validation RMSE (mean over folds); None without
    validation metrics (selecting on test frames would flatter the margin)."""
    return best_row(selection_values(folds, BASELINES), higher_is_better=False)


def selection_note(folds: list[dict[str, float]], base: str | None) -> str:
    """What the table's selection was made on, with the validation RMSE of the chosen baseline."""
    if base is None:
        return ("strongest trivial baseline: none selected (no validation RMSE of a baseline; selection never uses the test views)"
                if any(any(f"rmse_{b}" in f for f in folds) for b in BASELINES) else "no trivial baseline was run")
    return (f"strongest trivial baseline: {base} ({LABELS[base]}), chosen on the {SELECTION} (validation sequences of the "
            f"training views: {_mean(folds, f'{VAL}rmse_{base}'):.4f} N), not on the test views")


def pooled(folds: list[dict[str, float]], metric: str, method: str, sfx: str = "") -> float:
    """``metric`` (rmse | maxae) of ``method`` over the test frames of all folds together (suffix
    ``sfx``: a view ``.v90`` or a cell ``.Skin1.c1``); NaN when a fold with the metric lacks its
    frame count (results logged before counts were)."""
    key, count = f"{metric}_{method}{sfx}", f"n_frames{sfx}"
    have = [f for f in folds if key in f and f[key] == f[key]]
    if not have:
        return float("nan")
    if metric == "maxae":
        return float(max(f[key] for f in have))
    if any(count not in f for f in have):
        return float("nan")
    return pooled_rmse([f[key] for f in have], [f[count] for f in have])


def _fmt(v: float, digits: int = 4) -> str:
    return f"{v:.{digits}f}" if v == v else "-"


def table1(folds: list[dict[str, float]]) -> tuple[pd.DataFrame, str]:
    """Rows: skin x condition and all; the proposed network's RMSE / Max-AE (mean over folds and
    pooled over all folds' frames), the strongest baseline's RMSE (chosen on validation) and the margin."""
    base = strongest_baseline(folds)
    rows = []
    for skin, cond in (*CELLS, (None, None)):
        sfx = f".{skin}.c{cond}" if skin else ""
        row = {"Soft object": skin or "All test dataset", "Condition": cond if cond else "",
               "RMSE (N)": _cell(folds, f"rmse_proposed{sfx}"), "Max-AE (N)": _cell(folds, f"maxae_proposed{sfx}"),
               "RMSE pooled (N)": _fmt(pooled(folds, "rmse", "proposed", sfx)), "Max-AE pooled (N)": _fmt(pooled(folds, "maxae", "proposed", sfx))}
        if base:
            row[f"RMSE {base} (N)"] = _cell(folds, f"rmse_{base}{sfx}")
            d = _mean(folds, f"rmse_{base}{sfx}") - _mean(folds, f"rmse_proposed{sfx}")
            row["margin (N, + = proposed better)"] = f"{d:+.4f}" if d == d else "-"
        rows.append(row)
    return pd.DataFrame(rows), selection_note(folds, base)


def table2(folds: list[dict[str, float]], table_views: list[int]) -> tuple[pd.DataFrame, str]:
    """Rows: method x (RMSE, Max-AE); columns: the table's views, all views (mean over folds and
    pooled), the margin over the strongest baseline (RMSE, paired per test view) and the best-row
    mark (lowest validation RMSE)."""
    methods = methods_present(folds)
    base = strongest_baseline(folds)
    best = best_row(selection_values(folds, methods), higher_is_better=False)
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
            row["All views (mean over folds)"] = _cell(folds, f"{metric}_{m}")
            row["All views (pooled)"] = _fmt(pooled(folds, metric, m))
            row["val RMSE (selection)"] = _fmt(_mean(folds, f"{VAL}rmse_{m}")) if metric == "rmse" else ""
            row[f"margin over {base} (RMSE)" if base else "margin"] = margin if metric == "rmse" else ""
            row["best"] = "◀ best" if (metric == "rmse" and m == best) else ""
            rows.append(row)
    chosen = f"Best row and strongest baseline chosen on the {SELECTION} (validation sequences of the training views), not on the test views."
    if best is None:
        verdict = "No best row: no method has a validation RMSE (selection never uses the test views)."
    elif base is None:
        verdict = f"The best row is {LABELS[best]}; {selection_note(folds, None)}."
    elif best in BASELINES:
        verdict = f"A trivial baseline wins: {LABELS[best]} has the lowest validation RMSE."
    else:
        mg = paired_margin(per_view(folds, "proposed"), per_view(folds, base), higher_is_better=False) if "proposed" in methods else None
        if mg is None or mg.n == 0:
            verdict = f"The best row is {LABELS[best]}."
        else:
            # a verdict needs the paired test: a positive mean margin within the spread over views is a tie
            significant = (mg.p == mg.p and mg.p < 0.05) or (mg.sd == 0 and mg.diff != 0)   # every view agrees
            outcome = ("beats" if mg.diff > 0 else "loses to") if significant else "ties (no significant difference with)"
            verdict = (f"The best row is {LABELS[best]}; on the test views the proposed network {outcome} the strongest baseline "
                       f"({LABELS[base]}): margin {mg.describe(4, ' N')} in RMSE per test view (positive: the proposed network is better).")
    return pd.DataFrame(rows), chosen + " " + verdict


TABLE2_NOTE = ("RMSE / Max-AE in N over the test frames of unseen views (all views: every test frame; mean over folds, and pooled "
               "over the test frames of all folds together). Margin: the strongest baseline's "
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
                             footnote=f"RMSE / Max-AE in N over the test frames of each skin x condition (mean over folds; pooled: "
                                      f"the test frames of all folds together). {note}; margin = its RMSE minus the proposed network's.")
    t2, verdict = table2(folds, [int(v) for v in table_views])
    n_views = len(per_view(folds, methods_present(folds)[0]))
    paths += write_table(t2, out_dir / "table2_methods_views", title=f"Table 2 ({name}): methods x unseen views",
                         footnote=TABLE2_NOTE.format(n=n_views) + " " + verdict + " " + convergence_note({name: fold_convergence(results)}))
    points = error_vs_view_points(folds, methods_present(folds))
    if len(points):
        paths.append(plot_error_vs_view(points, out_dir / "error_vs_view.png", title=f"{name}: RMSE against view distance"))
    return paths


def suture_tables_from_runs(cfg) -> list[Path]:
    """Tables 1 and 2 again from the completed mlflow runs (no retraining): of the experiments of
    ``tables.experiments`` into ``<report_dir>/<experiment>/``, or, with ``name=<experiment>``, of
    that one experiment (any completed suture experiment) into its own report folder."""
    cfg, named = named_experiment(cfg)
    parts = [p for ps in (cfg.dataset.get("report_joined") or {}).values() for p in ps]
    listed = cfg.tables.get("experiments")
    if listed is not None and parts:   # the parts of a split experiment are read with it
        cfg = OmegaConf.merge(cfg, {"tables": {"experiments": list(dict.fromkeys([*listed, *parts]))}})
    _, experiments = completed_experiment_runs(cfg)
    tidy = results_table(cfg, experiments)
    out = Path(cfg.paths.report_dir)
    paths: list[Path] = [write_provenance(experiments, out)]
    for exp, guests in joined_experiments(cfg, experiments):
        results = joined_fold_metrics(tidy, exp.name, [g.name for g in guests])
        written = write_experiment_tables(exp.name, results, out if named else out / exp.name, list(cfg.dataset.get("table_views", [90, 65, 55, 30])))
        if not written:
            if named:
                raise ConfigError(f"experiment '{named}' (run {exp.parent.info.run_id}) has no suture method metrics: not a suture experiment?")
            log.warning("experiment %s has no suture method metrics: no table", exp.name)
        paths += written
    log.info("suture tables written to %s", out)
    return paths
