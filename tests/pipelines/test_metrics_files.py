"""A run's metrics files: the full file keeps every value, the headline file (DVC's metric) at most 20
keys chosen by name or glob, in the order asked."""

import json

from pipelines.fold_loop import headline_keys
from pipelines.metrics_files import HEADLINE_MAX, headline_path, select_headline, write_metrics
from tests.conftest import compose_cfg


def test_select_headline_by_name_and_glob_in_order_capped():
    m = {"alpha.C0": 1.0, "alpha.C1": 2.0, "beta.C1": 3.0, "beta_react.C1": 4.0, "n": 5.0, "val/f1.mean": 0.7}
    assert list(select_headline(m, ["val/f1.mean", "beta.*", "alpha.*", "missing"])) == ["val/f1.mean", "beta.C1", "alpha.C0", "alpha.C1"]
    assert select_headline(m, ["n", "n", "*"]) == {"n": 5.0, **{k: m[k] for k in sorted(m) if k != "n"}}   # each key once
    many = {f"k{i:03d}": float(i) for i in range(50)}
    assert list(select_headline(many, ["k04*", "k0*"])) == [f"k{i:03d}" for i in range(40, 50)] + [f"k{i:03d}" for i in range(10)]
    assert len(select_headline(many, [])) == HEADLINE_MAX and len(select_headline(m, [])) == len(m)
    assert select_headline({"a": float("nan"), "b": 1.0, "c": float("inf")}, ["*"]) == {"b": 1.0}   # not comparable: left out


def test_write_metrics_writes_both_files_and_leaves_no_temporary(tmp_path):
    path = tmp_path / "reports" / "metrics" / "x.json"
    full, head = write_metrics(path, {"a.mean": 0.1234567, "a.U1.mean": 2.0, "b.mean": 3.0}, ["a.mean", "b.mean"], digits=3)
    assert full == path and head == headline_path(path) == tmp_path / "reports" / "metrics" / "headline" / "x.json"
    assert json.loads(full.read_text()) == {"a.mean": 0.123, "a.U1.mean": 2.0, "b.mean": 3.0}
    assert json.loads(head.read_text()) == {"a.mean": 0.123, "b.mean": 3.0}
    assert sorted(p.name for p in path.parent.rglob("*") if p.is_file()) == ["x.json", "x.json"]


def test_an_experiments_headline_is_its_objective_and_the_tables_columns():
    cfg = compose_cfg("train", ["experiment=scleral_lstm_h500"])
    keys = headline_keys(cfg, ("beta", "f1"))
    assert keys == ["val/f1.mean", "convergence.folds_still_improving", "beta.mean", "f1.mean"]
