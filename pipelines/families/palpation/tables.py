"""Tables of the palpation family in the shapes of the paper's Tables II (architectures), III
(ablation) and IV (unseen tissue, three-axis forces), from fold results: mean ± SD over folds (or
over recordings, Table IV) per task and tissue, with significance marks against a pre-registered
reference (paired by fold; Table IV: a mixed model with the operator as random effect), and beside
each an overall summary with the trivial baselines' rows, the best row marked and every model's
margin over the strongest baseline (paired by fold)."""

from __future__ import annotations

import logging
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd

from core.errors import UnknownNameError
from datasets.palpation.scene import TASKS
from datasets.palpation.tissue import TISSUES
from pipelines.statistics import best_row, mark, paired_margin, paired_vs_reference, rm_anova
from pipelines.tables import convergence_note, fold_convergence, mean_sd, write_table
from pipelines.tracking import completed_experiment_runs, fold_metrics, fold_runs, named_experiment, results_table, write_provenance

log = logging.getLogger(__name__)

TASK_NAMES = {"right": "Right-hand palpation", "left": "Left-hand palpation", "bimanual": "Bimanual palpation"}
STATS_NOTE = ("Marks (*): p < 0.05 against the reference model in a paired t-test over folds, Bonferroni-corrected for the "
              "number of comparisons, run where the repeated-measures ANOVA (statsmodels AnovaRM, subjects = folds) of that "
              "cell is significant; no sphericity correction is applied.")


def in_data_order(found: set[str], known: tuple[str, ...] | list[str]) -> list[str]:
    """The labels the data has: the simulator's in its order, then any others (an imported set's own
    task / tissue names) sorted. A simulator label the data lacks gets no row or column."""
    return [k for k in known if k in found] + sorted(found - set(known))


def metric_cells(runs: list[FoldRun], axis: str) -> tuple[list[str], list[str]]:
    """The (tasks, tissues) of the per-cell metrics ``<rmse|r2>_<axis>.<task>.<tissue>`` of ``runs``
    (labels hold no '.': the importer refuses them)."""
    tasks, tissues = set(), set()
    for r in runs:
        for key in r.metrics:
            for metric in ("rmse", "r2"):
                head = f"{metric}_{axis}."
                if key.startswith(head) and key.count(".") == 2:
                    task, tissue = key[len(head):].split(".")
                    tasks.add(task)
                    tissues.add(tissue)
    return in_data_order(tasks, TASKS), in_data_order(tissues, list(TISSUES))


def r2_columns(tissues: list[str]) -> dict[str, str]:
    return {f"R2 {t}": f"R² {t}" for t in tissues}


NEAR_ZERO_VAR = 0.01                 # a fold's test target variance below 1 % of the pooled variance: its R² is unstable


@dataclass
class FoldRun:
    variant: str
    fold: str
    metrics: dict[str, float]
    recordings: pd.DataFrame | None = None  # per-recording RMSE / R2 (recording_metrics.csv)
    skipped: str | None = None              # why the variant did not run on this fold (an absent input), or None


@dataclass(frozen=True)
class Pooled:
    """All test predictions of all folds of one variant together (out of fold): ``n`` samples,
    ``rmse`` N, ``r2`` (against the pooled mean; NaN without spread) and the folds whose own test
    target variance is below ``NEAR_ZERO_VAR`` x the pooled one."""

    n: int
    rmse: float
    r2: float
    low_variance_folds: tuple[str, ...]


def pooled(runs: list[FoldRun], variant: str, key: str) -> Pooled | None:
    """Pooled out-of-fold RMSE / R² of ``variant`` for ``key`` ('fz' or 'fz.<task>.<tissue>') from the
    per-fold sums the family logs (``sum_n_``, ``sum_y_``, ``sum_yy_``, ``sum_se_``); None without them."""
    folds = [r for r in runs if r.variant == variant and f"sum_n_{key}" in r.metrics and r.metrics[f"sum_n_{key}"] > 0]
    if not folds:
        return None
    n, sy, syy, se = (sum(float(r.metrics[f"sum_{s}_{key}"]) for r in folds) for s in ("n", "y", "yy", "se"))
    sst = syy - sy**2 / n
    var = max(sst / n, 0.0)
    r2 = 1.0 - se / sst if sst > 1e-12 * max(syy, 1e-300) else float("nan")

    def fold_var(r: FoldRun) -> float:
        m = r.metrics
        k = m[f"sum_n_{key}"]
        return m[f"sum_yy_{key}"] / k - (m[f"sum_y_{key}"] / k) ** 2

    low = tuple(r.fold for r in folds if fold_var(r) < NEAR_ZERO_VAR * var or fold_var(r) <= 1e-12)
    return Pooled(int(n), float(np.sqrt(se / n)), float(r2), low)


def pooled_cell(runs: list[FoldRun], variant: str, key: str, metric: str, digits: int) -> str:
    """' [pooled value]' for a table cell, '' when the sums were not logged."""
    p = pooled(runs, variant, key)
    if p is None:
        return ""
    v = p.rmse if metric == "rmse" else p.r2
    return f" [{v:.{digits}f}]" if v == v else " [-]"


def variance_note(runs: list[FoldRun], axes: tuple[str, ...] = ("fz", "fx", "fy")) -> str:
    """The footnote's sentence on folds (and task / tissue cells of a fold) whose test target
    variance is near zero, where a fold's R² says little; '' when there are none."""
    hits = []
    variants = list(dict.fromkeys(r.variant for r in runs))
    keys = {k[len("sum_n_"):] for r in runs for k in r.metrics if k.startswith("sum_n_") and k[len("sum_n_"):].split(".")[0] in axes}
    for v in variants:
        for key in sorted(keys):
            p = pooled(runs, v, key)
            if p is not None and p.low_variance_folds:
                hits.append(f"{v} {key.replace('.', ' ', 1).replace('.', '/')}: {', '.join(p.low_variance_folds)}")
    if not hits:
        return ""
    shown = "; ".join(hits[:6]) + (f"; and {len(hits) - 6} more" if len(hits) > 6 else "")
    return (f"Near-zero target variance: in these folds the test force varies by less than {NEAR_ZERO_VAR:.0%} of its pooled "
            f"variance, so their R² (and the fold mean) is unstable; read the pooled values [in brackets]: {shown}.")


def skipped_note(runs: list[FoldRun]) -> str:
    """The footnote's sentence naming each skipped variant and why; '' when none was skipped."""
    why = {}
    for r in runs:
        if r.skipped and not any(o.variant == r.variant and not o.skipped for o in runs):
            why.setdefault(r.variant, r.skipped)
    if not why:
        return ""
    return "Skipped (an input the variant needs is absent from the store): " + "; ".join(f"{v}: {w}" for v, w in why.items()) + "."


def _values(runs: list[FoldRun], key: str) -> pd.DataFrame:
    return pd.DataFrame([{"fold": r.fold, "variant": r.variant, "value": r.metrics[key]} for r in runs if key in r.metrics])


def best_variant(runs: list[FoldRun], key: str = "r2_fz") -> str:
    df = _values(runs, key)
    return str(df.groupby("variant")["value"].mean().idxmax())


def fold_table(runs: list[FoldRun], reference: str, axis: str = "fz", digits: int = 2) -> pd.DataFrame:
    """Rows (task, variant); columns RMSE and R² per tissue, 'mean ± SD' over folds with marks and
    the pooled out-of-fold value in brackets. Skipped variants have no rows (the footnote names them)."""
    variants = list(dict.fromkeys(r.variant for r in runs if not r.skipped))
    tasks, tissues = metric_cells(runs, axis)
    rows = []
    for task in tasks:
        for v in variants:
            row = {"task": TASK_NAMES.get(task, task), "model": v}
            for metric in ("rmse", "r2"):
                for tissue in tissues:
                    key = f"{metric}_{axis}.{task}.{tissue}"
                    df = _values(runs, key)
                    if df.empty or v not in set(df["variant"]):
                        row[f"{metric.upper()} {tissue}"] = "-"
                        continue
                    vals = df[df["variant"] == v]["value"]
                    cell = mean_sd(float(vals.mean()), float(vals.std(ddof=1)) if len(vals) > 1 else None, digits)
                    cell += pooled_cell(runs, v, f"{axis}.{task}.{tissue}", metric, digits)
                    if v != reference:
                        _, p_anova = rm_anova(df)
                        if p_anova == p_anova and p_anova < 0.05:
                            cmp = paired_vs_reference(df, reference).get(v)
                            cell += mark(cmp.p) if cmp else ""
                    row[f"{metric.upper()} {tissue}"] = cell
            rows.append(row)
    return pd.DataFrame(rows).rename(columns=r2_columns(tissues))


TABLE4_ROWS = [("Fz baseline", "fz_baseline", "fz"), ("Fz unseen tissue", "fz_unseen_tissue", "fz"),
               ("Fz unseen tissue, training mean", "mean_unseen_tissue", "fz"),
               ("Fz unseen tissue, ridge on IMU", "ridge_imu_unseen_tissue", "fz"), ("Fz combined", "combined", "fz"),
               ("Fy combined", "combined", "fy"), ("Fx combined", "combined", "fx")]
TABLE4_NOTE = ("Marks (*): p < 0.05 for the row's effect against 'Fz baseline' (5-fold, Fz only) in a linear mixed model of the "
               "per-recording metric of the cell (fixed effect: the row; random intercept: the operator, statsmodels MixedLM), "
               "Bonferroni-corrected over the compared rows: recordings of one operator are not independent samples, and the "
               "two protocols have different folds, so a test paired by fold is not possible here.")


@dataclass(frozen=True)
class TableSettings:
    """What an experiment's tables compare against (its ``tables`` config node and its variants).

    ``reference``: the pre-registered model the significance marks test against; with
    ``reference_rule='best_on_test'`` the paper's choice instead (the highest mean test R² of Fz),
    labelled so in the footnote. ``baselines``: the variants that are trivial baselines."""

    reference: str | None = None
    reference_rule: str = "preregistered"
    baselines: tuple[str, ...] = ()

    RULES = ("preregistered", "best_on_test")

    def __post_init__(self) -> None:
        if self.reference_rule not in self.RULES:
            raise UnknownNameError(f"unknown tables.reference_rule '{self.reference_rule}'; valid: {', '.join(self.RULES)}")

    @classmethod
    def from_config(cls, cfg: dict) -> "TableSettings":
        """From a resolved experiment config (a dict): ``tables.reference`` / ``reference_rule``; the
        baselines are the variants whose overrides set ``model.estimator.kind``."""
        tables = cfg.get("tables") or {}
        variants = (cfg.get("protocol") or {}).get("variants") or {}
        baselines = tuple(v for v, spec in variants.items() if any(
            str(o).startswith("model.estimator.kind=") and str(o).split("=", 1)[1] not in ("null", "None", "")
            for o in (spec or {}).get("overrides", [])))
        return cls(tables.get("reference"), str(tables.get("reference_rule", "preregistered")), baselines)

    def choose_reference(self, runs: list[FoldRun], default: str) -> tuple[str, str]:
        """(reference variant, how it was chosen: the footnote's words)."""
        runs = [r for r in runs if not r.skipped]
        variants = {r.variant for r in runs}
        if self.reference_rule == "best_on_test":
            models = [r for r in runs if r.variant not in self.baselines]
            best = best_variant(models or runs)
            return best, f"the best model on the test folds ({best}, highest mean test R² of Fz; the paper's choice, selected on test)"
        ref = self.reference or default
        if ref not in variants:
            # a subset of the variants was run: say so in the footnote rather than lose the finished folds
            log.warning("tables.reference '%s' is not a variant of this experiment (variants: %s); the best model on test is used, "
                        "labelled so", ref, ", ".join(sorted(variants)))
            best, how = TableSettings(None, "best_on_test", self.baselines).choose_reference(runs, default)
            return best, f"{how}, as the pre-registered '{ref}' was not run"
        return ref, f"the pre-registered reference model ({ref}, named in the experiment config before testing)"


def by_fold(runs: list[FoldRun], variant: str, key: str) -> dict[str, float]:
    """fold -> metric of one variant (the folds it has the metric for)."""
    return {r.fold: float(r.metrics[key]) for r in runs if r.variant == variant and key in r.metrics}


def summary_table(runs: list[FoldRun], baselines: tuple[str, ...], axis: str = "fz", digits: int = 3) -> tuple[pd.DataFrame, str]:
    """One row per variant over all test recordings of a fold: R² and RMSE of ``axis`` (mean ± SD
    over folds), the validation R², and each model's margin over the strongest baseline (the one
    with the highest mean test R², among the baselines run on the same folds), paired by fold
    (pipelines.statistics.paired_margin). The best row (highest mean test R²) is marked. Returns the
    table and the footnote's sentence on who wins."""
    variants = list(dict.fromkeys(r.variant for r in runs))
    r2, rmse_key, val_key = f"r2_{axis}", f"rmse_{axis}", f"val/r2_{axis}"
    ax = axis.capitalize()
    means = {v: float(np.mean(list(by_fold(runs, v, r2).values()))) for v in variants if by_fold(runs, v, r2)}
    best = best_row(means, higher_is_better=True)
    present = [b for b in baselines if b in variants]

    def strongest_for(v: str) -> str | None:
        """The strongest baseline with folds in common with ``v`` (same protocol)."""
        folds = set(by_fold(runs, v, r2))
        cands = {b: means[b] for b in present if b != v and folds & set(by_fold(runs, b, r2))}
        return best_row(cands, higher_is_better=True)

    skipped = {r.variant for r in runs if r.skipped} - {r.variant for r in runs if not r.skipped}
    rows = []
    for v in variants:
        row = {"model": v + (" (baseline)" if v in present else "") + (" (skipped)" if v in skipped else "")}
        for label, key in ((f"R² {ax}", r2), (f"RMSE {ax} [N]", rmse_key), (f"val R² {ax}", val_key)):
            vals = list(by_fold(runs, v, key).values())
            row[label] = mean_sd(float(np.mean(vals)), float(np.std(vals, ddof=1)) if len(vals) > 1 else None, digits) if vals else "-"
        pool = pooled(runs, v, axis)
        row[f"pooled R² / RMSE {ax}"] = "-" if pool is None else (
            f"{pool.r2:.{digits}f}" if pool.r2 == pool.r2 else "-") + f" / {pool.rmse:.{digits}f} N"
        ref = strongest_for(v) if v not in present and v not in skipped else None
        if ref is not None:
            row["strongest baseline"] = ref
            row[f"margin R² {ax}"] = paired_margin(by_fold(runs, v, r2), by_fold(runs, ref, r2)).describe(digits)
            row[f"margin RMSE {ax} [N]"] = paired_margin(by_fold(runs, v, rmse_key), by_fold(runs, ref, rmse_key),
                                                                higher_is_better=False).describe(digits)
        else:
            row["strongest baseline"] = row[f"margin R² {ax}"] = row[f"margin RMSE {ax} [N]"] = "-"
        row["best"] = "◀ best" if v == best else ""
        rows.append(row)
    if not present:
        verdict = "No trivial baseline was run in this experiment."
    elif best in present:
        verdict = f"A trivial baseline wins: {best} has the highest mean test R² of {ax}."
    else:
        verdict = f"The best row is a model ({best}); the margins say by how much each model beats the strongest baseline."
    return pd.DataFrame(rows), verdict


SUMMARY_NOTE = ("All rows over every test recording of each fold, mean ± SD over folds; 'pooled': RMSE and R² of all test "
                "predictions of all folds together (out of fold, R² against the pooled mean); 'val R²' on the validation recordings "
                "carved from each fold's training groups (what selection may use). Margin: model minus the strongest baseline "
                "(highest mean test R² among the trivial baselines on the same folds; positive = the model is better), mean ± SD "
                "of the per-fold differences with a paired t-test over folds.")


POOLED_NOTE = ("[In brackets]: the pooled out-of-fold value of the cell, RMSE or R² over all test predictions of all folds "
               "together (a fold with a nearly constant force can make its own R² very negative and dominate the mean).")


def mixed_model_p(cell: pd.DataFrame, baseline: str, other: str, value: str, group: str = "operator") -> float:
    """p of ``other``'s fixed effect against ``baseline`` in ``value ~ variant + (1 | group)`` over
    the per-recording rows of both (statsmodels MixedLM, REML); NaN when it cannot be fitted."""
    import warnings

    import statsmodels.formula.api as smf

    d = cell[cell["variant"].isin([baseline, other])][["variant", value, group]].dropna()
    if d["variant"].nunique() < 2 or len(d) < 4 or d[group].nunique() < 2 or np.allclose(d[value], d[value].iloc[0]):
        return float("nan")
    d = d.assign(is_other=(d["variant"] == other).astype(float))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            fit = smf.mixedlm(f"{value} ~ is_other", d, groups=d[group]).fit(reml=True)
        p = float(fit.pvalues["is_other"])
    except (np.linalg.LinAlgError, ValueError):
        return float("nan")
    return p if np.isfinite(p) else float("nan")


def recording_table(runs: list[FoldRun], baseline: str, rows_spec: list[tuple[str, str, str]], digits: int = 2) -> pd.DataFrame:
    """Table IV: rows (label, variant, axis) per task; 'mean ± SD' over recordings; marks from a mixed
    model (operator as random intercept) of each Fz row against ``baseline`` (Bonferroni over the
    compared rows)."""
    per = {}
    for r in runs:
        if r.recordings is not None:
            per.setdefault(r.variant, []).append(r.recordings)
    frames = {v: pd.concat(fs, ignore_index=True).assign(variant=v) for v, fs in per.items()}
    base = frames.get(baseline)
    compared = [v for _, v, a in rows_spec if a == "fz" and v != baseline and v in frames]
    out = []
    every = pd.concat(list(frames.values()), ignore_index=True) if frames else pd.DataFrame(columns=["task", "tissue"])
    tasks = in_data_order({str(t) for t in every["task"]}, TASKS)
    tissues = in_data_order({str(t) for t in every["tissue"]}, list(TISSUES))
    for task in tasks:
        for label, variant, axis in rows_spec:
            if variant not in frames:
                continue
            f = frames[variant]
            f = f[(f["axis"] == axis) & (f["task"] == task)]
            row = {"task": TASK_NAMES.get(task, task), "prediction": label}
            for metric in ("rmse", "r2"):
                for tissue in tissues:
                    g = f[f["tissue"] == tissue]
                    if g.empty:
                        row[f"{metric.upper()} {tissue}"] = "-"
                        continue
                    vals = g[metric].dropna()
                    cell = mean_sd(float(vals.mean()), float(vals.std(ddof=1)) if len(vals) > 1 else None, digits)
                    cell += pooled_cell(runs, variant, f"{axis}.{task}.{tissue}", metric, digits)
                    if axis == "fz" and variant != baseline and base is not None:
                        b = base[(base["axis"] == "fz") & (base["task"] == task) & (base["tissue"] == tissue)]
                        p = mixed_model_p(pd.concat([g, b], ignore_index=True), baseline, variant, metric)
                        cell += mark(min(1.0, p * max(1, len(compared))) if p == p else p)
                    row[f"{metric.upper()} {tissue}"] = cell
            out.append(row)
    return pd.DataFrame(out).rename(columns=r2_columns(tissues))


def _write_with_summary(df: pd.DataFrame, runs: list[FoldRun], settings: TableSettings, stem: Path, title: str, footnote: str,
                        axis: str = "fz") -> list[Path]:
    summary, verdict = summary_table(runs, settings.baselines, axis)
    by_variant: dict[str, list[tuple[str, dict[str, float]]]] = {}
    for r in runs:
        by_variant.setdefault(r.variant, []).append((r.fold, r.metrics))
    conv = convergence_note({v: fold_convergence(f) for v, f in by_variant.items()})
    extra = " ".join(n for n in (variance_note(runs), skipped_note(runs), conv) if n)
    paths = write_table(df, stem, title=title, footnote=f"{POOLED_NOTE} {footnote} {verdict} {extra}".strip())
    paths += write_table(summary, stem.with_name(stem.name + "_summary"), title=f"{title}: overall, with the trivial baselines",
                         footnote=f"{SUMMARY_NOTE} {verdict} {extra}".strip())
    return paths


def write_experiment_tables(name: str, runs: list[FoldRun], out_dir: Path, settings: TableSettings | None = None) -> list[Path]:
    """The table this experiment reproduces, chosen by its variants, and its overall summary with the
    baselines' rows and margins. An experiment without variants (one model, any name) gets the
    Table II shape with one row, named by the experiment."""
    settings = settings or TableSettings()
    if not runs:
        return []
    if {r.variant for r in runs} == {""}:
        runs = [replace(r, variant=name) for r in runs]
    variants = {r.variant for r in runs}
    if "fz_baseline" in variants:
        df = recording_table(runs, "fz_baseline", TABLE4_ROWS)
        return _write_with_summary(df, runs, settings, out_dir / "table4_unseen_tissue_three_axis",
                                   f"Table IV ({name}): unseen tissue (leave one tissue out) and three-axis forces, mean ± SD over recordings",
                                   TABLE4_NOTE)
    if "all" in variants:
        ref, how = settings.choose_reference(runs, "all")
        df = fold_table(runs, ref)
        return _write_with_summary(df, runs, settings, out_dir / "table3_ablation",
                                   f"Table III ({name}): ablation, RMSE [N] and R² (mean ± SD over folds)",
                                   STATS_NOTE.replace("the reference model", how))
    ref, how = settings.choose_reference(runs, best_variant(runs))
    df = fold_table(runs, ref)
    return _write_with_summary(df, runs, settings, out_dir / "table2_architectures",
                               f"Table II ({name}): architectures, RMSE [N] and R² (mean ± SD over folds)", STATS_NOTE.replace("the reference model", how))


def local_runs(results: list[tuple[str, dict[str, float]]], report_dir: Path) -> list[FoldRun]:
    """Fold results of a just finished experiment (names 'variant/fold') with their recording metrics;
    a fold the loop skipped has its reason in ``<report_dir>/<name>/skipped.txt``."""
    runs = []
    for name, metrics in results:
        variant, _, fold = name.rpartition("/")
        rec, skip = report_dir / name / "recording_metrics.csv", report_dir / name / "skipped.txt"
        runs.append(FoldRun(variant, fold or name, metrics, pd.read_csv(rec) if rec.exists() else None,
                            skip.read_text().strip() or "skipped" if skip.exists() else None))
    return runs


def run_config(tracker, parent) -> dict:
    """The resolved experiment config a parent run logged (config.json; empty when it has none)."""
    import json

    if not any(a.path == "config.json" for a in tracker.client.list_artifacts(parent.info.run_id)):
        log.warning("run %s has no config.json: its tables use the default reference and no baseline rows", parent.info.run_id)
        return {}
    with tempfile.TemporaryDirectory() as tmp:
        return json.loads(Path(tracker.client.download_artifacts(parent.info.run_id, "config.json", tmp)).read_text())


def palpation_tables_from_runs(cfg) -> list[Path]:
    """Tables II-IV again from the completed mlflow runs (no retraining): of the experiments in
    ``tables.experiments`` (all completed ones when null), or of the one experiment ``name=<experiment>``
    names, whatever its name (its table shape follows its variants), written to its report folder."""
    cfg, only = named_experiment(cfg)
    out = Path(cfg.paths.report_dir)
    tracker, experiments = completed_experiment_runs(cfg)
    tidy = results_table(cfg, experiments)
    paths: list[Path] = [write_provenance(experiments, out)]
    for exp in experiments:
        name = exp.name
        runs = []
        metrics = dict(fold_metrics(tidy, name))
        for fold_name, run_id, skipped in fold_runs(tidy, name)[["fold", "run_id", "skipped"]].itertuples(index=False):
            variant, _, fold = fold_name.rpartition("/")
            if isinstance(skipped, str) and skipped:   # the fold loop's reason (locally <fold>/skipped.txt)
                runs.append(FoldRun(variant, fold, {}, None, skipped))
                continue
            rec = None
            if any(a.path == "recording_metrics.csv" for a in tracker.client.list_artifacts(run_id)):
                with tempfile.TemporaryDirectory() as tmp:  # a failing download is an error, not a missing file
                    rec = pd.read_csv(tracker.client.download_artifacts(run_id, "recording_metrics.csv", tmp))
            else:
                log.warning("run %s (%s) has no recording_metrics.csv: Table IV rows by recording leave it out", run_id, fold_name)
            runs.append(FoldRun(variant, fold, metrics[fold_name], rec))
        written = write_experiment_tables(name, runs, out if only else out / name, TableSettings.from_config(run_config(tracker, exp.parent)))
        if not written:
            log.warning("experiment %s has no completed folds: no table", name)
        paths += written
    log.info("palpation tables written to %s", out)
    return paths
