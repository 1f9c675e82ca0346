"""Aggregation and table rendering."""

import numpy as np
import pandas as pd
import pytest

from pipelines.tables import aggregate, mean_sd, write_table


def test_aggregate_mean_and_sample_sd():
    agg = aggregate([{"beta": 0.9, "f1": 0.5}, {"beta": 1.0, "f1": float("nan")}, {"beta": 0.8}])
    assert agg["beta.mean"] == pytest.approx(0.9)
    assert agg["beta.sd"] == pytest.approx(np.std([0.9, 1.0, 0.8], ddof=1))
    assert agg["f1.mean"] == 0.5 and "f1.sd" not in agg  # one finite value: no SD


def test_mean_sd_format():
    assert mean_sd(0.91234, 0.0312) == "0.912 ± 0.031"
    assert mean_sd(0.5, None) == "0.500"
    assert mean_sd(float("nan"), 0.1) == "-"


def test_write_table_files(tmp_path):
    df = pd.DataFrame({"user": ["U1", "U2"], "C0": [3.1, 2.4]})
    paths = write_table(df, tmp_path / "t1", title="Table I", footnote="alpha in %")
    assert [p.suffix for p in paths] == [".md", ".csv", ".tex"]
    md = paths[0].read_text()
    assert md.startswith("### Table I") and "| U1" in md and "alpha in %" in md
    assert pd.read_csv(paths[1]).equals(df)
    assert "\\begin{tabular}" in paths[2].read_text()
