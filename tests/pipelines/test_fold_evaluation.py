"""The fold loop writes a family's evaluation tables (``FoldEvaluation.tables``) as CSV files: one
per table, named by its key, the same bytes as pandas' own ``to_csv(index=False)``, nothing else left
in the folder."""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipelines.families.base import FoldEvaluation
from pipelines.fold_loop import write_evaluation_tables


def test_each_table_is_written_as_its_csv_in_order(tmp_path):
    rng = np.random.default_rng(0)
    preds = pd.DataFrame({"recording_id": ["a", "a", "b"], "y": rng.random(3), "pred": rng.random(3)})
    per_rec = pd.DataFrame({"recording_id": ["a", "b"], "rmse": [0.5, 0.25]})
    plot = tmp_path / "fold0" / "timeline.png"
    out = tmp_path / "fold0"
    paths = write_evaluation_tables(FoldEvaluation({"rmse": 0.4}, {"predictions": preds, "recording_metrics": per_rec}, [plot]), out)
    assert paths == [out / "predictions.csv", out / "recording_metrics.csv"]   # the plots are the family's own files
    assert (out / "predictions.csv").read_text() == preds.to_csv(index=False)
    pd.testing.assert_frame_equal(pd.read_csv(out / "recording_metrics.csv"), per_rec)
    assert sorted(p.name for p in out.iterdir()) == ["predictions.csv", "recording_metrics.csv"]   # no temporary file left


def test_an_evaluation_without_tables_writes_nothing(tmp_path):
    assert write_evaluation_tables(FoldEvaluation({"accuracy": 1.0}), tmp_path / "f") == []
    assert list((tmp_path / "f").iterdir()) == []
