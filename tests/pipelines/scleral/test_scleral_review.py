"""Review fixes of the scleral honest evaluation: the operating-point tables read only the folds of
the run behind them and refuse predictions of another store; C1m is matched on the predictor's
fold's validation recordings; a group without a baseline says so; the alarm-cost table reports the
judged-false share and the alarm levels."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pipelines.families.scleral.matching import checkpoint_validation_ids
from pipelines.families.scleral.operating import load_fold_predictions
from pipelines.families.scleral.replay import replay_tables
from pipelines.families.scleral.reports import mark_and_margin


def _pred(ids: list[str]) -> pd.DataFrame:
    return pd.DataFrame({"recording_id": np.repeat(ids, 3), "t": np.tile([10, 20, 30], len(ids)), "prob": 0.2, "score": 0.2, "label": 0})


def _save(path: Path, table: pd.DataFrame) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    table.to_csv(path, index=False)


def test_fold_predictions_only_of_the_named_folds(tmp_path):
    """Leftover folds of another run (another protocol's fold_3, a smoke run's holdout) are on disk;
    only the named folds are read, in the given order, with their validation tables."""
    _save(tmp_path / "fold_1/predictions.csv", _pred(["U1-T000"]))
    _save(tmp_path / "fold_1/validation/predictions.csv", _pred(["U0-T006"]))
    _save(tmp_path / "fold_0/predictions.csv", _pred(["U2-T000"]))
    _save(tmp_path / "fold_3/predictions.csv", _pred(["U9-T999"]))      # leftover
    _save(tmp_path / "holdout/predictions.csv", _pred(["U3-T000"]))     # leftover
    store = {"U1-T000", "U2-T000", "U0-T006", "U3-T000"}
    folds = load_fold_predictions(tmp_path, ["fold_1", "fold_0"], store)
    assert [f.fold for f in folds] == ["fold_1", "fold_0"]
    assert list(folds[0].val["recording_id"].unique()) == ["U0-T006"] and folds[1].val is None
    assert set(pd.concat([f.test for f in folds])["recording_id"]) == {"U1-T000", "U2-T000"}


def test_fold_predictions_refused_when_missing_or_from_another_store(tmp_path):
    _save(tmp_path / "holdout/predictions.csv", _pred(["U1-T000", "U1-T077"]))
    with pytest.raises(FileNotFoundError, match="fold_0"):
        load_fold_predictions(tmp_path, ["fold_0"], {"U1-T000"})
    with pytest.raises(ValueError, match="not in the store.*U1-T077"):
        load_fold_predictions(tmp_path, ["holdout"], {"U1-T000"})
    _save(tmp_path / "holdout/validation/predictions.csv", _pred(["U0-T050"]))
    with pytest.raises(ValueError, match="validation predictions.*U0-T050"):
        load_fold_predictions(tmp_path, ["holdout"], {"U1-T000", "U1-T077"})


def _folds_json(root: Path, exp: str, folds: list[dict]) -> None:
    (root / exp).mkdir(parents=True, exist_ok=True)
    (root / exp / "folds.json").write_text(json.dumps(folds))


def test_c1m_matched_on_the_checkpoints_fold_validation_ids(tmp_path):
    folds = [{"name": "holdout", "train": ["U0-T000", "U0-T001"], "val": ["U0-T006", "U0-T007"], "test": ["U1-T000"]},
             {"name": "fold_1", "train": ["U0-T006"], "val": ["U0-T000"], "test": ["U2-T000"]}]
    _folds_json(tmp_path / "reports", "scleral_lstm_h500", folds)
    ckpt = tmp_path / "checkpoints/scleral/scleral_lstm_h500/holdout/best.ckpt"
    store = ["U0-T000", "U0-T001", "U0-T006", "U0-T007", "U1-T000", "U2-T000"]
    ids, where = checkpoint_validation_ids(ckpt, tmp_path / "reports", store)
    assert ids == ["U0-T006", "U0-T007"] and not set(ids) & set(folds[0]["train"]) and not set(ids) & set(folds[0]["test"])
    assert where == "2 validation recordings of scleral_lstm_h500/holdout"
    assert checkpoint_validation_ids(tmp_path / "checkpoints/scleral/scleral_lstm_h500/fold_1/best.ckpt", tmp_path / "reports")[0] == ["U0-T000"]
    with pytest.raises(ValueError, match="not in the store"):
        checkpoint_validation_ids(ckpt, tmp_path / "reports", ["U0-T006"])
    with pytest.raises(KeyError, match="fold_7"):
        checkpoint_validation_ids(tmp_path / "checkpoints/scleral/scleral_lstm_h500/fold_7/best.ckpt", tmp_path / "reports")
    with pytest.raises(FileNotFoundError, match="scleral_lstm_h250"):
        checkpoint_validation_ids(tmp_path / "checkpoints/scleral/scleral_lstm_h250/holdout/best.ckpt", tmp_path / "reports")
    _folds_json(tmp_path / "reports", "scleral_noval", [{"name": "holdout", "train": ["a"], "val": [], "test": ["b"]}])
    with pytest.raises(ValueError, match="no validation recordings"):
        checkpoint_validation_ids(tmp_path / "checkpoints/scleral_noval/holdout/best.ckpt", tmp_path / "reports")


def test_a_group_without_a_baseline_says_so_in_the_footnote():
    df = pd.DataFrame([
        {"experiment": "lstm", "model": "lstm", "baseline": False, "horizon_ms": "500", "protocol": "holdout", "_f1": 0.6},
        {"experiment": "thr", "model": "thr", "baseline": True, "horizon_ms": "500", "protocol": "holdout", "_f1": 0.5},
        {"experiment": "kfold_lstm", "model": "lstm", "baseline": False, "horizon_ms": "500", "protocol": "kfold", "_f1": 0.7},
    ])
    per_user = {"lstm": {"U1": 0.6, "U2": 0.7}, "thr": {"U1": 0.5, "U2": 0.5}, "kfold_lstm": {"U1": 0.7}}
    table, notes = mark_and_margin(df, per_user, "_f1", "f1")
    margins = dict(zip(table["experiment"].str.strip("*"), table["margin_vs_best_baseline"], strict=True))
    assert margins["kfold_lstm"] == "-" and margins["lstm"].startswith("+0.150") and margins["thr"] == "-"
    assert len(notes) == 1 and "500 ms / kfold" in notes[0] and "no baseline" in notes[0] and "kfold_lstm" in notes[0]


def test_alarm_costs_report_the_judged_false_share_and_levels(tmp_path):
    rows = []
    per_rep = {"C0": [(0, 0), (0, 0)], "C1": [(2, 1), (2, 0)], "C1m": [(5, 3), (5, 3)], "C3": [(4, 2), (4, 0)]}  # (judged, false)
    for cond, reps in per_rep.items():
        for rep, (judged, false) in enumerate(reps):
            rows.append({"user": "U1", "rep": rep, "condition": cond, "alpha": 0.01, "n_events": 2, "n_predicted": 1, "n_react": 1,
                         "warning_times_s": [0.3], "false_alarms_per_min": 0.0, "n_false_alarms": 0, "n_alarms": judged,
                         "n_onsets": judged, "n_heeded": judged, "n_judged": judged, "n_judged_false": false,
                         "duration_s": 30.0})
    costs = replay_tables(pd.DataFrame(rows), tmp_path, {"C1m": 141.5}, 160.0, {"C1m": "5 validation recordings of x/holdout"})["alarm_costs"]
    share = dict(zip(costs["condition"], costs["judged_false_%"], strict=True))
    assert share["C1"] == 25.0 and share["C1m"] == 60.0 and share["C3"] == 25.0 and np.isnan(share["C0"])
    assert dict(zip(costs["condition"], costs["level_mN"], strict=True)) == {"C0": "-", "C1": 160.0, "C1m": 141.5, "C3": "-"}
    note = (tmp_path / "alarm_costs.md").read_text()
    assert "5 validation recordings of x/holdout" in note and "141.5 mN" in note and "AlarmJudge" in note


def test_false_alarms_are_counted_among_the_merged_alarms():
    """A chattering warning (runs 2 samples apart, merge gap 5) is one alarm; false alarms are counted
    among those merged alarms, so there are never more false alarms than alarms (C1m once reported
    2145 false alarms against 269 alarms)."""
    from pipelines.families.scleral.replay import merged_alarms

    mag = np.zeros(100)
    mag[60:64] = 200.0                                    # one unsafe event at 60..63 (threshold 160 mN)
    warn = np.zeros(100, dtype=bool)
    for s in (10, 13, 16, 19):                            # chatter: 4 runs of 1 sample, 2 apart -> one alarm, nothing unsafe near
        warn[s] = True
    warn[50:52] = warn[54:56] = True                      # two runs 2 apart -> one alarm, unsafe 60 within the look-back of 10
    warn[80:82] = True                                    # a lone false alarm
    got = merged_alarms(mag, warn, 160.0, lookback=10, merge_gap=5)
    assert (got.n_alarms, got.n_false) == (3, 2)          # by hand: [10, 20) false, [50, 56) genuine, [80, 82) false
    from pipelines.metrics.warning import event_counts

    assert event_counts(mag, warn, 100.0, 160.0, 10, 5).n_false_alarms == 5   # the unmerged count the table showed: 4 + 1 runs
    assert merged_alarms(mag, np.zeros(100, bool), 160.0, 10, 5) == type(got)(0, 0)
