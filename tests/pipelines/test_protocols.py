"""Protocols: property tests (no overlap, every recording tested once), determinism, errors."""

import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pipelines.protocols import PROTOCOLS, build_folds


def manifest(n_users, trials):
    rows = [{"recording_id": f"U{u}-T{t}", "user": f"U{u}", "trial": t} for u in range(n_users) for t in range(trials)]
    return pd.DataFrame(rows)


@settings(max_examples=40, deadline=None)
@given(n_users=st.integers(2, 6), trials=st.integers(2, 6), k=st.integers(2, 5), seed=st.integers(0, 1000), by_user=st.booleans())
def test_kfold_partitions_recordings(n_users, trials, k, seed, by_user):
    man = manifest(n_users, trials)
    group = "user" if by_user else "recording_id"
    if man[group].nunique() < k:
        with pytest.raises(ValueError):
            build_folds(man, {"name": "group_kfold", "group_col": group, "n_splits": k, "val_fraction": 0.0}, seed)
        return
    strat = None if by_user else "user"
    folds = build_folds(
        man, {"name": "group_kfold", "group_col": group, "n_splits": k, "stratify_col": strat, "val_fraction": 0.3, "val_group_col": "recording_id"}, seed
    )
    tested = [r for f in folds for r in f.test]
    assert sorted(tested) == sorted(man["recording_id"])  # each recording tested exactly once
    users = man.set_index("recording_id")["user"]
    for f in folds:
        assert not set(f.train) & set(f.test) and not set(f.val) & set(f.test) and not set(f.train) & set(f.val)
        assert set(f.train) | set(f.val) | set(f.test) == set(man["recording_id"])
        if by_user:
            assert not set(users[list(f.train) + list(f.val)]) & set(users[list(f.test)])
    again = build_folds(
        man, {"name": "group_kfold", "group_col": group, "n_splits": k, "stratify_col": strat, "val_fraction": 0.3, "val_group_col": "recording_id"}, seed
    )
    assert again == folds


@settings(max_examples=30, deadline=None)
@given(n_users=st.integers(2, 6), trials=st.integers(2, 8), seed=st.integers(0, 1000))
def test_holdout_by_user(n_users, trials, seed):
    man = manifest(n_users, trials)
    (fold,) = build_folds(man, {"name": "holdout", "group_col": "user", "train_groups": ["U0"], "val_fraction": 0.25}, seed)
    assert {r.split("-")[0] for r in fold.train + fold.val} == {"U0"}
    assert {r.split("-")[0] for r in fold.test} == {f"U{u}" for u in range(1, n_users)}
    assert len(fold.val) >= 1 and len(fold.train) >= 1


def test_clear_errors():
    man = manifest(3, 2)
    with pytest.raises(KeyError, match="valid: balanced_kfold, group_kfold, group_sets, holdout, leave_one_group_out, variants"):
        build_folds(man, {"name": "nonesuch"}, 0)
    with pytest.raises(KeyError, match="no column 'tissue'"):
        build_folds(man, {"name": "holdout", "group_col": "tissue", "train_groups": ["x"]}, 0)
    with pytest.raises(ValueError, match="no recording has user"):
        build_folds(man, {"name": "holdout", "group_col": "user", "train_groups": ["U9"]}, 0)
    assert "holdout" in PROTOCOLS.names()


def test_fold_seed_depends_on_seed_and_fold_not_on_variant():
    from pipelines.fold_loop import fold_seed

    assert fold_seed(0, "Dense-BiLSTM/fold0") == fold_seed(0, "all/fold0") == fold_seed(0, "fold0")
    assert len({fold_seed(0, f"fold{k}") for k in range(5)}) == 5
    assert fold_seed(1, "fold0") != fold_seed(0, "fold0")
    assert 0 <= fold_seed(123, "out_T150") < 2**31 - 1


def test_objective_names_the_variant_candidates(caplog):
    import math

    from pipelines.fold_loop import objective

    metrics = {"val/r2_fz.mean": 0.8, "r2_fz.mean": 0.1, "a/val/r2_fz.mean": 0.7, "b/val/r2_fz.mean": 0.9}
    assert objective(metrics, "val/r2_fz.mean") == 0.8
    assert objective(metrics, "b/val/r2_fz.mean") == 0.9
    with caplog.at_level("WARNING"):
        assert math.isnan(objective({"a/val/r2_fz.mean": 0.7}, "val/r2_fz.mean"))
    assert "a/val/r2_fz.mean" in caplog.text
    with caplog.at_level("WARNING"):
        assert math.isnan(objective({"r2_fz.mean": 0.7}, "val/r2_fz.mean"))
    assert "val_fraction" in caplog.text


def test_objective_refuses_a_test_metric():
    import pytest

    from pipelines.fold_loop import objective

    for key in ("r2_fz.mean", "a/r2_fz.mean"):
        with pytest.raises(ValueError, match="test metric"):
            objective({key: 0.5}, key)


@pytest.mark.slow
def test_balanced_kfold_is_the_same_in_every_process():
    """The folds must not depend on the interpreter's string-hash seed (set iteration order)."""
    import os
    import subprocess
    import sys

    from tests.conftest import ROOT

    code = (
        "import itertools, json, pandas as pd\n"
        "from pipelines.protocols import balanced_kfold\n"
        "rows = [dict(recording_id=f'{o}-{t}-{k}-{i}', operator=o, tissue=t, task=k) for i, (o, t, k) in enumerate(itertools.product("
        "['O1','O2','O3','O4'], ['T270','T250','T150','T120'], ['right','left','bimanual']*2))]\n"
        "print(json.dumps([f.test for f in balanced_kfold(pd.DataFrame(rows), ['task','tissue','operator'], 5, 0.1, seed=0)]))\n"
    )
    outs = set()
    for hash_seed in ("1", "2", "3"):
        env = dict(os.environ, PYTHONPATH=str(ROOT), PYTHONHASHSEED=hash_seed)
        outs.add(subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True, cwd=ROOT).stdout)
    assert len(outs) == 1


@settings(max_examples=30, deadline=None)
@given(n_pos=st.integers(2, 6), n_neg=st.integers(6, 20), seed=st.integers(0, 1000))
def test_stratified_validation_holds_a_rare_event_recording(n_pos, n_neg, seed):
    """val_stratify_col: every validation split of a leave-one-group-out holds a recording of the rare
    stratum (numeric column > 0) and one of the common one, where a plain draw of 15 % often holds none."""
    rows = [{"recording_id": f"P{p}-pos{i}", "phantom": p, "abnormal_fraction": 0.01} for p in range(3) for i in range(n_pos)]
    rows += [{"recording_id": f"P{p}-neg{i}", "phantom": p, "abnormal_fraction": 0.0} for p in range(3) for i in range(n_neg)]
    man = pd.DataFrame(rows)
    frac = man.set_index("recording_id")["abnormal_fraction"]
    cfg = {"name": "leave_one_group_out", "group_col": "phantom", "val_fraction": 0.15, "val_stratify_col": "abnormal_fraction"}
    folds = build_folds(man, cfg, seed)
    for f in folds:
        val = frac[list(f.val)]
        assert (val > 0).any() and (val == 0).any(), f
        assert not set(f.val) & set(f.train) and not set(f.val) & set(f.test)
        assert {r.split("-")[0] for r in f.val + f.train}.isdisjoint({r.split("-")[0] for r in f.test})
    assert build_folds(man, cfg, seed) == folds
    # the share of rare-event recordings in validation follows the training pool's (within one recording)
    for f in folds:
        pool = frac[list(f.train) + list(f.val)]
        assert abs(int((frac[list(f.val)] > 0).sum()) - len(f.val) * (pool > 0).mean()) <= 1.0


def test_stratified_validation_falls_back_to_a_random_draw(caplog):
    """A stratum with a single group cannot be stratified: a random draw, said in a warning."""
    man = pd.DataFrame([{"recording_id": f"r{i}", "g": i % 2, "flag": "a" if i else "b"} for i in range(10)])
    with caplog.at_level("WARNING"):
        (fold,) = build_folds(man, {"name": "holdout", "group_col": "g", "train_groups": [0], "val_fraction": 0.4,
                                    "val_stratify_col": "flag"}, 0)
    assert "cannot be stratified" in caplog.text and len(fold.val) == 2


@pytest.mark.parametrize("seed", range(8))
def test_a_level_stratifies_a_few_trials_on_whether_they_cross_it(seed):
    """``"<column>><level>"``: the strata are above / not above the level (8 trials, 20 %: 2 held out,
    one of each; a plain draw often takes two of one kind)."""
    peaks = [150.0, 210.0, 186.0, 127.0, 204.0, 119.0, 158.0, 240.0]
    rows = [{"recording_id": f"U0-T{i}", "user": "U0", "peak_force_mN": p} for i, p in enumerate(peaks)]
    rows += [{"recording_id": f"U1-T{i}", "user": "U1", "peak_force_mN": 200.0} for i in range(2)]
    man = pd.DataFrame(rows)
    base = {"name": "holdout", "group_col": "user", "train_groups": ["U0"], "val_fraction": 0.2}
    (fold,) = build_folds(man, {**base, "val_stratify_col": "peak_force_mN>160"}, seed)
    peak = man.set_index("recording_id")["peak_force_mN"]
    assert len(fold.val) == 2 and (peak[list(fold.val)] > 160).sum() == 1, fold
    assert sorted(fold.train + fold.val) == [f"U0-T{i}" for i in range(8)]
    # on > 0 (no level) every trial is in one stratum: a plain draw of the same size
    (same,) = build_folds(man, {**base, "val_stratify_col": "peak_force_mN"}, seed)
    assert same == build_folds(man, base, seed)[0]
    with pytest.raises(ValueError, match="level after '>' must be a number"):
        build_folds(man, {**base, "val_stratify_col": "peak_force_mN>high"}, seed)
    with pytest.raises(KeyError, match="no column 'peak'"):
        build_folds(man, {**base, "val_stratify_col": "peak>160"}, seed)
