"""What ``evaluate.py`` does: the closed-loop replay study (``replay.replay_study``), tables regenerated
from logged mlflow runs (no retraining), and evaluation of a saved checkpoint on a store."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import pandas as pd
import torch
from omegaconf import DictConfig

from core.errors import ConfigError
from core.files import atomic_write_text
from datasets.scleral.datamodule import ScleralWarningDataModule, WarningTaskSpec
from datasets.store.reader import open_store
from models.checkpoint_io import load_lightning
from models.scleral.warning_module import WarningModule
from pipelines.families.scleral.evaluation import EventScoring, at_false_alarm_rate, collect_predictions, evaluate_predictions, rising_branch
from pipelines.families.scleral.operating import MagnitudeCache, load_fold_predictions, operating_point
from pipelines.families.scleral.plots import plot_operating_curves
from pipelines.families.scleral.replay import CONDITIONS, replay_study
from pipelines.statistics import best_row, paired_margin, wilson_interval
from pipelines.tables import convergence_note, mean_sd, write_table
from pipelines.tracking import (
    ExperimentRuns,
    completed_experiment_runs,
    experiment_metrics,
    fold_metrics,
    fold_runs,
    latest_parent_runs,
    named_experiment,
    provenance_note,
    results_table,
    write_provenance,
)

log = logging.getLogger(__name__)

__all__ = ["evaluate_checkpoint", "replay_study", "tables_from_runs"]

COMPARISON_METRICS = (
    ("beta", 3), ("beta_react", 3), ("warning_time_median_s", 3), ("false_alarms_per_min", 2), ("precision", 3), ("recall", 3),
    ("f1", 3), ("auroc", 3),
)


def tables_from_runs(cfg: DictConfig) -> pd.DataFrame:
    """Model comparison (mean +- SD over folds, baseline rows, best row, margins over the strongest
    baseline), the operating curves and the matched false-alarm-rate table, and the replay tables,
    from completed mlflow runs and the prediction tables their folds saved (no retraining): of the
    experiments in ``tables.experiments`` (all completed ones when null), or of the one experiment
    ``name=<experiment>`` names (any name; its tables in its report folder, no replay tables)."""
    cfg, only = named_experiment(cfg)   # name=<experiment>: that one experiment, whatever its name
    tracker, experiments = completed_experiment_runs(cfg)
    tidy = results_table(cfg, experiments)
    baselines = set(cfg.dataset.get("report_baselines") or [])
    oracles = frozenset(str(e) for e in (cfg.dataset.get("oracle_experiments") or []))
    op_cfg = cfg.dataset.operating_point
    target = float(op_cfg.false_alarms_per_min)
    # the comparison table comes from mlflow alone; the operating-point tables score the saved predictions
    # against the store's force, so without the store they are left out (said), not the whole report
    store_path = Path(str(cfg.dataset.store))
    store = open_store(store_path) if store_path.exists() else None
    if store is None:
        log.warning("%s not found: the operating-point tables are left out (they score the folds' predictions against the store's "
                    "force); the comparison table is written. Make the store with: python -m datasets.simulate dataset=%s size=%s",
                    store_path, cfg.dataset.name, cfg.size)
    else:
        spec = WarningTaskSpec.for_store(cfg.dataset, store)  # the store's sample rate
        scoring = EventScoring.from_config(cfg.dataset.events, spec.sample_rate_hz)
        mags = MagnitudeCache(store)
        store_ids = set(store.manifest["recording_id"].astype(str))
    rows, ops = [], {}
    for exp in experiments:
        run = exp.parent   # its tags and parameters label the row; the numbers come from the tidy table
        m = experiment_metrics(tidy, exp.name)
        fold_names = [str(f) for f in fold_runs(tidy, exp.name)["fold"]]
        params = run.data.params
        model = run.data.tags.get("surgforce.model", "?")
        row = {"experiment": exp.name, "model": model, "baseline": model in baselines,
               "horizon_ms": params.get("dataset.label.horizon_ms", "?"), "protocol": run.data.tags.get("surgforce.protocol", "?"),
               "folds": len(fold_names), "_f1": m.get("f1.mean", float("nan"))}
        for key, digits in COMPARISON_METRICS:
            row[key] = mean_sd(m.get(f"{key}.mean", float("nan")), m.get(f"{key}.sd"), digits)
        tuned = {k[len("tuned."):-len(".mean")]: v for k, v in m.items() if k.startswith("tuned.") and k.endswith(".mean")}
        if "decision.cut.mean" in m:   # a network's probability cut, tuned on validation after fitting
            tuned["cut"] = m["decision.cut.mean"]
        row["tuned"] = ", ".join(f"{k}={v:.4g}" for k, v in sorted(tuned.items())) or "-"
        rows.append(row)
        if store is None:
            continue
        folds = load_fold_predictions(Path(str(cfg.tables.runs_dir)) / exp.name, fold_names, store_ids) if fold_names else []
        if folds:
            ops[exp.name] = operating_point(folds, spec, scoring, mags, store.manifest, target, int(op_cfg.n_cuts))
        else:
            log.warning("experiment %s has no completed fold runs: left out of the operating-point tables", exp.name)
    df = pd.DataFrame(rows)
    out = Path(cfg.paths.report_dir)
    if df.empty:
        log.warning("no completed experiments: no tables written")
        return df
    comparison, notes = mark_and_margin(df, {e: {u: v for u, v in o.f1_per_user.items()} for e, o in ops.items()}, "_f1", "f1", oracles)
    write_table(comparison, out / "model_comparison", title="Early-warning models and trivial baselines (mean ± SD over folds, test recordings)",
                footnote="beta: events warned strictly before the onset within the common look-back "
                         f"({cfg.dataset.events.lookback_ms:g} ms, every row alike); beta_react: warned at lead >= "
                         f"{cfg.dataset.events.reaction_ms:g} ms; warning time: median lead over predicted events (s); false alarms per minute "
                         "of test time; precision / recall / F1 per window at each predictor's own decision rule; baselines' tuned values "
                         "(level, noise, fit span) chosen on each fold's validation recordings. ** best F1 of its horizon / protocol group. "
                         "Networks' probability cut (tuned: cut) chosen on the same validation recordings by the same F1 search. "
                         "Margin: F1 of the model minus the strongest baseline of its group, paired over test users. " + " ".join(notes)
                         + " " + convergence_note({e.name: experiment_metrics(tidy, e.name) for e in experiments}) + " " + provenance_note(experiments, out))
    if ops:
        write_operating_tables(df, ops, target, out, cfg, oracles)
    replays = latest_parent_runs(tracker, None, kind="replay", size=str(cfg.size)) if only is None else {}
    replay_runs: list[ExperimentRuns] = []
    if replays:
        run = sorted(replays.values(), key=lambda r: r.info.start_time)[-1]
        replay_runs = [ExperimentRuns(str(run.data.tags.get("surgforce.experiment", "replay")), run, list(tracker.child_runs(run.info.run_id)))]
        by_cond = dict(fold_metrics(results_table(cfg, replay_runs), replay_runs[0].name))   # condition -> its metrics
        users = sorted({k.split(".", 1)[1] for m in by_cond.values() for k in m if k.startswith("alpha.")})
        t1 = pd.DataFrame([{"user": u, **{c: round(100 * by_cond[c][f"alpha.{u}"], 2) for c in CONDITIONS if c in by_cond}} for u in users])
        source = f"from the replay run ({provenance_note(replay_runs, out)})"
        write_table(t1, out / "table1_alpha_from_runs", title="Table I: unsafe force time percentage alpha (%)", footnote=source)
        t2 = pd.DataFrame([{"user": u, **{c: _ratio(by_cond[c], u) for c in CONDITIONS[1:] if c in by_cond}} for u in users])
        write_table(t2, out / "table2_beta_from_runs", title="Table II: successful prediction rate beta", footnote=source)
    write_provenance(experiments + replay_runs, out)
    log.info("tables written to %s", out)
    return comparison


def _group(row) -> tuple[str, str]:
    return str(row["horizon_ms"]), str(row["protocol"])


def mark_and_margin(df: pd.DataFrame, per_user: dict[str, dict[str, float]], value_col: str, label: str,
                    oracles: frozenset[str] | set[str] = frozenset()) -> tuple[pd.DataFrame, list[str]]:
    """Mark the best row (``value_col``, higher better) of each (horizon, protocol) group with **, and
    give each non-baseline row its margin over the group's strongest baseline, paired over the
    ``per_user`` units (experiment -> user -> value). ``oracles``: ceiling rows (privileged simulator
    state): labelled "oracle (not deployable)", never the best row nor a baseline; their margin is the
    headroom, said in the footnote. Returns the table and footnote sentences."""
    out = df.copy()
    out["margin_vs_best_baseline"] = "-"
    is_oracle = out["experiment"].isin(oracles)
    out.loc[is_oracle, "model"] = out.loc[is_oracle, "model"].astype(str) + ": oracle (not deployable)"
    notes = []
    for key, grp in out.groupby(out.apply(_group, axis=1)):
        deployable = grp[~grp["experiment"].isin(oracles)]
        best = best_row(dict(zip(deployable["experiment"], deployable[value_col], strict=True)))
        base = grp[grp["baseline"] & ~grp["experiment"].isin(oracles)]
        strongest = best_row(dict(zip(base["experiment"], base[value_col], strict=True))) if len(base) else None
        for i in grp.index:
            exp = out.at[i, "experiment"]
            if exp == best:
                out.at[i, "experiment"] = f"**{exp}**"
            if strongest is not None and not out.at[i, "baseline"]:
                mg = paired_margin(per_user.get(exp, {}), per_user.get(strongest, {}))
                out.at[i, "margin_vs_best_baseline"] = f"{'headroom ' if exp in oracles else ''}{mg.describe(3)} vs {strongest}"
                if exp in oracles:
                    bound = ("a deployable predictor trained on these trials can gain at most about this much" if mg.diff > 0 else
                             "the learned ceiling does not beat the baseline on this metric: trained on these trials, even the network "
                             "that knows the hidden state gains nothing here, and the row bounds nothing (a learned ceiling is limited by "
                             "its training data as any model is)")
                    notes.append(f"Horizon {key[0]} ms / {key[1]}: headroom of the ceiling {exp} over the strongest baseline {strongest} "
                                 f"({label}, oracle minus baseline): {mg.describe(3)}; {bound} (a learned ceiling: the same network "
                                 "given the simulator's hidden state, dataset.privileged_channels).")
        if best is not None and strongest is not None and best == strongest:
            notes.append(f"Horizon {key[0]} ms / {key[1]}: the baseline {strongest} has the best {label}; no model beats it.")
        if strongest is None and (~grp["baseline"]).any():
            models = ", ".join(str(e) for e in grp.loc[~grp["baseline"], "experiment"])
            notes.append(f"Horizon {key[0]} ms / {key[1]}: no baseline was run under this protocol, so {models} has no margin ('-'); "
                         "compare it with the baselines of another protocol only with care (other folds, other test users).")
    return out.drop(columns=[value_col]), notes


def write_operating_tables(df: pd.DataFrame, ops: dict, target: float, out: Path, cfg: DictConfig,
                           oracles: frozenset[str] = frozenset()) -> list[Path]:
    """The operating-curve plot (all predictors), the curves as CSV, the matched false-alarm-rate table and
    the table at one test false-alarm rate (``oracles``: ceiling rows, labelled, never the best)."""
    paths = [plot_operating_curves({e: rising_branch(o.curve) for e, o in ops.items()}, out / "operating_curves.png", target)]
    curves = pd.concat([o.curve.assign(experiment=e) for e, o in ops.items()], ignore_index=True)
    atomic_write_text(out / "operating_curves.csv", curves.to_csv(index=False))
    rows = []
    for _, r in df.iterrows():
        o = ops.get(r["experiment"])
        if o is None or not o.matched:
            continue
        mt = o.matched
        rows.append({"experiment": r["experiment"], "model": r["model"], "baseline": r["baseline"], "horizon_ms": r["horizon_ms"],
                     "protocol": r["protocol"], "cut": ", ".join(f"{c:.4g}" for c in o.cuts.values()),
                     "beta": round(mt["beta"], 3), "beta_react": round(mt["beta_react"], 3),
                     "warning_time_median_s": round(mt["warning_time_median_s"], 3),
                     "false_alarms_per_min": round(mt["false_alarms_per_min"], 2), "warning_share": round(mt["warning_share"], 3),
                     "precision": round(mt["precision"], 3), "beta_react 95% CI": _interval(mt["beta_react"], mt["n_events"]),
                     "n_events": int(mt["n_events"]), "_v": mt["beta_react"]})
    if rows:
        table, notes = mark_and_margin(pd.DataFrame(rows), {e: o.matched_per_user for e, o in ops.items()}, "_v", "beta_react", oracles)
        paths += write_table(table, out / "matched_false_alarm_rate", title=f"Predictors at a common false-alarm rate ({target:g} /min)",
                             footnote=f"Per fold the decision threshold (cut: probability for a network, |F| level in mN for a baseline) is the "
                                      f"most sensitive one whose false-alarm rate on the fold's VALIDATION recordings is at most {target:g} /min "
                                      "(on the curve's rising branch, see evaluation.cut_for_rate); "
                                      "the row reports TEST figures at that cut (the test false-alarm rate may differ); warning_share: share of test "
                                      "time warned; precision: per window. ** best beta_react of "
                                      "its group; margin: beta_react minus the strongest baseline's, paired over test users; 95% CI: Wilson interval over "
                                      "the n_events test events. " + " ".join(notes))
    equal = []
    for _, r in df.iterrows():
        o = ops.get(r["experiment"])
        if o is None:
            continue
        at = at_false_alarm_rate(o.curve, target)
        at["n_events"] = int(o.curve["n_events"].max()) if "n_events" in o.curve else 0
        model = f"{r['model']}: oracle (not deployable)" if r["experiment"] in oracles else r["model"]
        equal.append({"experiment": r["experiment"], "model": model, "horizon_ms": r["horizon_ms"], "protocol": r["protocol"],
                      "beta": round(at["beta"], 3), "beta 95% CI": _interval(at["beta"], at["n_events"]),
                      "beta_react": round(at["beta_react"], 3), "beta_react 95% CI": _interval(at["beta_react"], at["n_events"]),
                      "warning_time_median_s": round(at["warning_time_median_s"], 3), "n_events": at["n_events"],
                      "deployed: test false alarms / min": round(o.matched["false_alarms_per_min"], 2) if o.matched else float("nan"),
                      "deployed: beta_react": round(o.matched["beta_react"], 3) if o.matched else float("nan")})
    if equal:
        paths += write_table(pd.DataFrame(equal), out / "equal_test_false_alarm_rate",
                             title=f"Predictors at one TEST false-alarm rate ({target:g} /min), interpolated on each one's test curve",
                             footnote=f"beta, beta_react and the median lead interpolated linearly in the false-alarm rate at {target:g} /min on each "
                                      "predictor's pooled test operating curve (its rising branch): the operating points are equal, unlike the "
                                      "matched table's, whose cuts are chosen on validation and whose test rates differ; NaN: the curve never "
                                      "reaches that rate. 'deployed': the test figures at the validation-chosen cut (matched_false_alarm_rate), "
                                      "the cut a deployment would use. 95% CI: Wilson intervals over the n_events test events.")
    return paths


def _interval(rate: float, n: float) -> str:
    """'[lo-hi]' Wilson 95 % interval of an event share over ``n`` events ('-' when undefined)."""
    if not (rate == rate) or not n:
        return "-"
    lo, hi = wilson_interval(min(max(float(rate), 0.0), 1.0) * float(n), int(n))
    return f"[{lo:.3f}-{hi:.3f}]"


def _ratio(m: dict, user: str) -> str:
    n, p = m.get(f"n_events.{user}", 0.0), m.get(f"n_predicted.{user}", 0.0)
    return f"{p / n:.3f} ({int(p)}/{int(n)})" if n else "-"


def evaluate_checkpoint(cfg: DictConfig) -> dict[str, float]:
    """Metrics of a saved checkpoint on (a subset of) a store's recordings."""
    cc = cfg.checkpoint
    module = load_lightning(WarningModule, cc.path).eval()
    spec = WarningTaskSpec.from_dict(module.hparams.task)
    store = open_store(cc.store or cfg.dataset.store)
    man = store.manifest
    if cc.get("users"):
        man = man[man["user"].astype(str).isin([str(u) for u in cc.users])]
    ids = list(man["recording_id"])
    if not ids:
        raise ConfigError(f"no recordings selected in {store.path} (users={cc.get('users')})")
    dm = ScleralWarningDataModule(store, [], [], ids, spec, eval_batch_size=int(cfg.dataset.loader.eval_batch_size))
    dm.setup()
    with torch.inference_mode():
        preds = [module.predict_step(b, i) for i, b in enumerate(dm.predict_dataloader())]
    table = collect_predictions(preds, ids)
    scoring = EventScoring.from_config(cfg.dataset.events, spec.sample_rate_hz)
    metrics, _ = evaluate_predictions(table, {r: dm.magnitude(r) for r in ids}, spec, scoring, store.manifest,
                                      cut=float(module.decision_cut))   # the cut tuned on the training run's validation recordings
    out = Path(cfg.paths.report_dir)
    atomic_write_text(out / "checkpoint_metrics.json", json.dumps(metrics, indent=1, sort_keys=True))
    log.info("checkpoint %s on %d recordings: %s", cc.path, len(ids), {k: round(v, 4) for k, v in metrics.items() if "." not in k})
    return metrics
