"""Tables of the endovascular family in the paper's shapes.

- Offline (per training experiment): action accuracy and force-mode accuracy per class on the
  held-out phantoms, mean +- SD over the leave-one-phantom-out folds, per training data (variant),
  beside the trivial baselines run on the same folds (the majority action; the force threshold) and
  the margin of the CNN over them.
- Table 1 (closed loop): success rate (SR, successes / episodes) and average operating time (AOT,
  mean robot time of the successful episodes) per method and training data, cases I(a, b) on the
  medical model and II(a, b, c) on the designed models, with the random policy and the expert planner.
- Case III: SR and AOT of the eye-hand collaborative servoing (obstacle and branch passing) per
  method, with the avoiding attempts and the peak operating force.
- Recoveries: episodes whose tip entered a wrong branch (cases I and II) and how many still reached
  the target (the paper: 53 of 61), and the II(c) starts inside a wrong branch.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pandas as pd

from datasets.endovascular.datamodule import case_group
from pipelines.statistics import intervals_separate, rate_with_interval, wilson_interval
from pipelines.tables import convergence_note, fold_convergence, mean_sd, write_table
from pipelines.tracking import completed_experiment_runs, fold_metrics, results_table, write_provenance

log = logging.getLogger(__name__)

MEDICAL_CASES = ("I(a)", "I(b)")
DESIGNED_CASES = ("II(a)", "II(b)", "II(c)")
CASE3 = ("III(a)", "III(b)")

OFFLINE_COLUMNS = (("action.accuracy", "action acc."), ("action.balanced_accuracy", "action bal. acc."), ("majority.accuracy", "majority-action acc."),
                   ("force.acc_level0", "force: normal acc."), ("force.acc_level1", "force: abnormal acc."),
                   ("force.balanced_accuracy", "force bal. acc."), ("threshold.balanced_accuracy", "threshold bal. acc."))


def _vals(folds: list[dict[str, float]], key: str) -> list[float]:
    return [float(m[key]) for m in folds if key in m and m[key] == m[key]]


def _cell(folds: list[dict[str, float]], key: str) -> str:
    v = _vals(folds, key)
    return mean_sd(float(np.mean(v)), float(np.std(v, ddof=1)) if len(v) > 1 else None, 3) if v else "-"


def offline_table(folds: list[tuple[str, dict[str, float]]]) -> pd.DataFrame:
    """One row per training data (variant; '' for a plain protocol): fold count and the offline metrics."""
    variants: dict[str, list[dict[str, float]]] = {}
    for name, m in folds:
        variants.setdefault(name.rpartition("/")[0] or "(all)", []).append(m)
    rows = []
    for v, ms in variants.items():
        row = {"training data": v, "folds": len(ms)}
        row.update({label: _cell(ms, key) for key, label in OFFLINE_COLUMNS})
        margin = [a - b for a, b in zip(_vals(ms, "action.accuracy"), _vals(ms, "majority.accuracy"), strict=False)]
        row["action acc. - majority"] = mean_sd(float(np.mean(margin)), float(np.std(margin, ddof=1)) if len(margin) > 1 else None, 3) if margin else "-"
        fm = [a - b for a, b in zip(_vals(ms, "force.balanced_accuracy"), _vals(ms, "threshold.balanced_accuracy"), strict=False)]
        row["force bal. acc. - threshold"] = mean_sd(float(np.mean(fm)), float(np.std(fm, ddof=1)) if len(fm) > 1 else None, 3) if fm else "-"
        rows.append(row)
    return pd.DataFrame(rows)


def write_offline_table(folds: list[tuple[str, dict[str, float]]], out_dir: Path, name: str) -> list[Path]:
    if not any("action.accuracy" in m or "force.accuracy" in m for _, m in folds):
        return []
    return write_table(offline_table(folds), Path(out_dir) / "offline_accuracy", title=f"{name}: offline accuracy on the held-out phantoms",
                       footnote="mean ± SD over the leave-one-phantom-out folds; action acc. over the 5 actions of every test decision, "
                                "force over every 90 Hz test window (normal / abnormal from physics events); baselines fitted on the same "
                                "training recordings: the most frequent training action, the force threshold maximising the training "
                                "balanced accuracy; the force-mode CNN's cut on its log-odds of abnormal is chosen by the same balanced-accuracy search "
                                "on the fold's validation recordings. " + convergence_note({name: fold_convergence(folds)}))


# ------------------------------------------------------------------------------------------- closed loop

def method_rows(condition: str, group: str) -> tuple[str, str]:
    """(Method, Training data) of a condition in Table 1 for test group I or II."""
    if condition.startswith("yang_"):
        return "Yang's method (fixed sequence)", f"Case {condition[5:]} data"
    return {"cnn_case": ("Our method (CNN servoing, BC)", f"Case {group} data" if group else "Case data"),
            "cnn_multi": ("Our method (CNN servoing, BC)", "Multi-data"),
            "cnn_multi_dagger": ("Our method (CNN servoing, BC + DAgger)", "Multi-data + DAgger states"),
            "cnn_multi_threshold": ("CNN actions + force threshold", "Multi-data"), "random": ("Random policy", "-"),
            "push_servo": ("Always push + force-mode CNN avoid (trivial)", "Multi-data"),
            "expert": ("Expert planner (upper bound)", "demonstrator")}.get(condition, (condition, "-"))


def _sr_aot(rows: pd.DataFrame) -> tuple[str, str]:
    """('SR% (k/n) [Wilson 95 % interval]', 'AOT mean ± SD over the successes')."""
    rows = rows[rows.applicable.astype(bool)]
    if not len(rows):
        return "-", "-"
    ok = rows[rows.success.astype(bool)]
    aot = mean_sd(float(ok.time_s.mean()), float(ok.time_s.std(ddof=1)) if len(ok) > 1 else None, 1) if len(ok) else "-"
    return rate_with_interval(len(ok), len(rows)), aot


def _interval(rows: pd.DataFrame) -> tuple[float, float]:
    rows = rows[rows.applicable.astype(bool)]
    return wilson_interval(int(rows.success.astype(bool).sum()), len(rows))


def summary_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Per condition: the success rate over cases I + II together and over case III, each with its
    Wilson 95 % interval, and the AOT over the successes (mean ± SD)."""
    rows = []
    group = frame.case.map(case_group)
    for cond in dict.fromkeys(frame.condition):
        sub = frame[(frame.condition == cond) & frame.applicable.astype(bool)]
        if not len(sub):
            continue
        i_ii, iii = sub[group[sub.index].isin(("I", "II"))], sub[group[sub.index].eq("III")]
        sr12, aot12 = _sr_aot(i_ii) if len(i_ii) else ("-", "-")
        sr3, aot3 = _sr_aot(iii) if len(iii) else ("-", "-")
        rows.append({"Method": condition_name(cond), "Cases I + II SR [95% CI]": sr12, "Cases I + II AOT (s)": aot12,
                     "Case III SR [95% CI]": sr3, "Case III AOT (s)": aot3})
    return pd.DataFrame(rows)


def closed_loop_verdict(frame: pd.DataFrame, model: str = "cnn_multi", baseline: str = "push_servo") -> str:
    """One sentence comparing the Wilson intervals of ``model`` and ``baseline`` over cases I + II."""
    group = frame.case.map(case_group)
    pick = {c: frame[(frame.condition == c) & group.isin(("I", "II"))] for c in (model, baseline)}
    if any(not r.applicable.astype(bool).any() for r in pick.values()):
        return ""
    a, b = _interval(pick[model]), _interval(pick[baseline])
    side = intervals_separate(a, b)
    words = {1: "above", -1: "below", 0: "overlapping"}[side]
    tail = ("the difference is beyond the episodes' noise" if side else
            "the episodes cannot tell them apart (more episodes: navigation.episodes_per_case)")
    return (f"Verdict (cases I + II, Wilson 95 % intervals): {condition_name(model)} [{100 * a[0]:.0f}-{100 * a[1]:.0f}] is {words} "
            f"{condition_name(baseline)} [{100 * b[0]:.0f}-{100 * b[1]:.0f}]: {tail}.")


def table1(frame: pd.DataFrame) -> pd.DataFrame:
    """The paper's Table 1: per test model, method and training data, SR and AOT (s) per case."""
    rows = []
    for model, group, cases in (("Medical vessel model", "I", MEDICAL_CASES), ("Designed vessel model", "II", DESIGNED_CASES)):
        present = [c for c in cases if (frame.case == c).any()]
        if not present:
            continue
        for cond in dict.fromkeys(frame.condition):
            sub = frame[(frame.condition == cond) & frame.case.isin(present)]
            if not sub.applicable.astype(bool).any():
                continue
            method, data = method_rows(cond, group)
            row = {"Test model": model, "Method": method, "Training data": data}
            for c in cases:
                sr, aot = _sr_aot(frame[(frame.condition == cond) & (frame.case == c)])
                row[f"Case {c} SR"], row[f"Case {c} AOT (s)"] = sr, aot
            rows.append(row)
    return pd.DataFrame(rows).fillna("-")  # a test model's rows have no cells for the other model's cases


def case3_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Case III: SR and AOT per case and over both, operating-time range, avoiding attempts, peak force."""
    rows = []
    for cond in dict.fromkeys(frame.condition):
        sub = frame[(frame.condition == cond) & frame.case.isin(CASE3) & frame.applicable.astype(bool)]
        if not len(sub):
            continue
        method, data = method_rows(cond, "III")
        row = {"Method": method, "Training data": data}
        for c in CASE3:
            row[f"Case {c} SR"], row[f"Case {c} AOT (s)"] = _sr_aot(sub[sub.case == c])
        row["Case III SR"], row["Case III AOT (s)"] = _sr_aot(sub)
        ok = sub[sub.success.astype(bool)]
        row["time range (s)"] = f"{ok.time_s.min():.1f}-{ok.time_s.max():.1f}" if len(ok) else "-"
        row["avoiding attempts (range)"] = f"{int(sub.n_avoid.min())}-{int(sub.n_avoid.max())}"
        row["peak force (N, range)"] = f"{sub.max_force_n.min():.3f}-{sub.max_force_n.max():.3f}"
        rows.append(row)
    return pd.DataFrame(rows)


def recoveries_table(frame: pd.DataFrame) -> pd.DataFrame:
    """Per condition: wrong-branch entries in cases I and II and how many reached the target after."""
    rows = []
    for cond in dict.fromkeys(frame.condition):
        sub = frame[(frame.condition == cond) & frame.case.map(case_group).isin(("I", "II")) & frame.applicable.astype(bool)]
        if not len(sub):
            continue
        wrong = sub[sub.entered_wrong_branch.astype(bool)]
        start = sub[sub.started_in_wrong_branch.astype(bool)]
        rows.append({"Method": condition_name(cond), "episodes (I + II)": len(sub), "entered a wrong branch": len(wrong),
                     "recovered (reached the target) [95% CI]": rate_with_interval(int(wrong.success.astype(bool).sum()), len(wrong)),
                     "started in a wrong branch (II(c))": len(start),
                     "recovered from the start [95% CI]": rate_with_interval(int(start.success.astype(bool).sum()), len(start))})
    return pd.DataFrame(rows)


def condition_name(cond: str) -> str:
    method, data = method_rows(cond, "")
    return f"{method}, {data}" if data not in ("-", "") else method


def write_study_tables(frame: pd.DataFrame, out_dir: Path, footnote: str = "") -> dict[str, pd.DataFrame]:
    """Table 1, the case III table and the recoveries table under ``out_dir`` (md / csv / tex)."""
    out = {"table1": table1(frame), "case3": case3_table(frame), "recoveries": recoveries_table(frame), "summary": summary_table(frame)}
    footnote = " ".join(x for x in (footnote, "SR: success rate, (successes / episodes) [Wilson 95 % interval]; AOT: mean ± SD of "
                                    "the successful episodes' robot time.", *(closed_loop_verdict(frame, m) for m in ("cnn_multi", "cnn_multi_dagger"))) if x)
    titles = {"summary": "Closed loop on the held-out phantoms: cases I + II together and case III, with intervals",
              "table1": "Table 1: closed-loop navigation on the held-out phantoms (SR, AOT)",
              "case3": "Case III: eye-hand collaborative servoing (obstacle and branch passing)",
              "recoveries": "Recoveries from wrong branches (cases I and II)"}
    for name, df in out.items():
        if len(df):
            write_table(df, Path(out_dir) / name, title=titles[name], footnote=footnote)
    return out


def endovascular_tables_from_runs(cfg) -> list[Path]:
    """The offline table again from the completed mlflow runs, and the study tables again from the
    navigation study's episodes (``tables.navigation_episodes``), under ``paths.report_dir``."""
    _, experiments = completed_experiment_runs(cfg)
    tidy = results_table(cfg, experiments)
    out = Path(cfg.paths.report_dir)
    paths: list[Path] = [write_provenance(experiments, out)]
    for exp in experiments:
        paths += write_offline_table(fold_metrics(tidy, exp.name), out / exp.name, exp.name)
    episodes = cfg.tables.get("navigation_episodes")
    if episodes and Path(str(episodes)).exists():
        frame = pd.read_csv(str(episodes))
        for name in write_study_tables(frame, out / "navigation"):
            paths.append(out / "navigation" / f"{name}.md")
    elif episodes:
        log.warning("no navigation episodes at %s (run evaluate.py dataset=endovascular mode=navigation): no Table 1", episodes)
    log.info("endovascular tables written to %s", out)
    return paths
