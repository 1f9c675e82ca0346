"""protocol=unseen_view (group_sets): train / validation / test view sets from config; the default
is the paper's (train 75 / 60 / 45, test every other view) and equals the generic holdout split
fold for fold; validation comes only from training views; bad sets are refused with the views named."""

from __future__ import annotations

import pandas as pd
import pytest

from pipelines.protocols import build_folds
from tests.conftest import compose_cfg

VIEWS = [90, 85, 80, 75, 70, 65, 60, 55, 50, 45, 40, 35, 30]


def _manifest() -> pd.DataFrame:
    rows = [{"recording_id": f"s{v}-{k}", "view_deg": v, "sequence": f"s{v}-{k}"} for v in VIEWS for k in range(4)]
    return pd.DataFrame(rows)


def _views(man: pd.DataFrame, ids) -> set[int]:
    return set(man.set_index("recording_id").loc[list(ids), "view_deg"])


def test_default_is_the_papers_split_and_the_generic_holdout():
    man = _manifest()
    cfg = compose_cfg("train", ["experiment=suture_table1"])
    (fold,) = build_folds(man, dict(cfg.protocol), 0)
    assert _views(man, fold.train + fold.val) == {75, 60, 45} and _views(man, fold.test) == set(VIEWS) - {75, 60, 45}
    assert fold.val and not set(fold.val) & set(fold.train)
    generic = {k: v for k, v in dict(cfg.protocol).items() if k not in ("test_groups", "val_groups", "link_col")} | {"name": "holdout"}
    (same,) = build_folds(man, generic, 0)
    assert (fold.name, fold.train, fold.val, fold.test) == (same.name, same.train, same.val, same.test)


def test_configured_group_sets_and_validation_views():
    man = _manifest()
    p = {"name": "group_sets", "group_col": "view_deg", "train_groups": [75, 60, 45], "test_groups": [90, 30], "val_groups": [60]}
    (fold,) = build_folds(man, p, 0)
    assert _views(man, fold.train) == {75, 45} and _views(man, fold.val) == {60} and _views(man, fold.test) == {90, 30}
    assert len(fold.train) == 8 and len(fold.val) == 4 and len(fold.test) == 8   # views in no set (e.g. 65) are left out


@pytest.mark.parametrize("change, message", [
    ({"val_groups": [90]}, "val_groups \\[.90.\\] are not training groups"),
    ({"test_groups": [60, 30]}, "in both train_groups and test_groups"),
    ({"train_groups": [75, 61]}, "train_groups \\[.61.\\] have no recording"),
    ({"val_groups": [75, 60, 45]}, "nothing left to train on"),
])
def test_bad_group_sets_are_refused(change, message):
    p = {"name": "group_sets", "group_col": "view_deg", "train_groups": [75, 60, 45]} | change
    with pytest.raises(ValueError, match=message):
        build_folds(_manifest(), p, 0)


@pytest.mark.parametrize("protocol", ["unseen_view", "leave_one_view_out"])
def test_a_pull_filmed_by_two_cameras_never_sits_on_both_sides(protocol):
    """Recordings of one physical pull (one ``sequence``) from a training view and a test view: the
    training-side copy leaves training and validation (by hand: the shared sequences are known)."""
    man = _manifest()
    shared = pd.DataFrame([{"recording_id": f"twin-{v}-{k}", "view_deg": v, "sequence": f"pull{k}"} for k in range(3) for v in (75, 90)])
    man = pd.concat([man, shared], ignore_index=True)
    cfg = compose_cfg("train", ["experiment=suture_table1", f"protocol={protocol}"])
    folds = build_folds(man, dict(cfg.protocol), 0)
    seq = man.set_index("recording_id")["sequence"]
    for fold in folds:
        tested = set(seq[list(fold.test)])
        assert not tested & set(seq[list(fold.train + fold.val)]), fold.name
    if protocol == "unseen_view":
        (fold,) = folds
        assert not {f"twin-75-{k}" for k in range(3)} & set(fold.train + fold.val)   # their pulls are tested at 90 deg
        assert {f"twin-90-{k}" for k in range(3)} <= set(fold.test)
