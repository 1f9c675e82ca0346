"""The mlflow run tree of a multi-stage fold (the suture family's shape: an encoder stage, then
stages built on it): parent run -> fold run -> one run per stage, each with its params, its
checkpoint artifact and the metrics the family attributes to it; an interrupted fold resumed
reuses its fold run and its stage runs (a finished stage's run is left as it was, not duplicated).
Two small estimator stages stand in for the networks, so the test runs in seconds."""

from __future__ import annotations

import pickle
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from omegaconf import OmegaConf

from pipelines.families.base import Family
from pipelines.families.suture.adapter import SutureFamily
from pipelines.stages import Stage, run_stages
from pipelines.tracking import COMPLETE_TAG, KIND_TAG, PARENT_TAG, STAGE_TAG, Tracker


class _Data:
    ids = {"train": ["a"], "val": [], "test": ["b"]}

    def arrays(self, split: str) -> dict[str, np.ndarray]:
        y = np.arange(4.0) if split == "train" else np.array([1.0, 2.0])
        return {"y": y}


@dataclass
class _Mean:
    """A FoldEstimator: the training mean (``offset`` added), ``crash`` raises in fit."""

    offset: float = 0.0
    crash: bool = False
    state: dict[str, Any] = field(default_factory=dict)
    checkpoint_name = "mean.pkl"
    fits = 0

    def fit_fold(self, dm: Any) -> None:
        if self.crash:
            raise RuntimeError("simulated crash")
        type(self).fits += 1
        self.state = {"mean": float(dm.arrays("train")["y"].mean()) + self.offset}

    def predict_fold(self, dm: Any) -> list[dict[str, Any]]:
        return [{"pred": np.full(2, self.state["mean"])}]

    def save(self, path: str | Path) -> Path:
        Path(path).parent.mkdir(parents=True, exist_ok=True)
        Path(path).write_bytes(pickle.dumps(self.state))
        return Path(path)

    @classmethod
    def load(cls, path: str | Path) -> "_Mean":
        return cls(state=pickle.loads(Path(path).read_bytes()))


def _stages(crash_second: bool = False) -> list[Stage]:
    return [Stage("encoder", lambda f: _Mean(0.0)), Stage("ridge_position", lambda f: _Mean(1.0, crash=crash_second))]


@pytest.mark.slow
def test_each_stage_of_a_fold_has_a_nested_run_reused_on_resume(tmp_path):
    cfg = OmegaConf.create({"tracking": {"experiment": "t", "uri": f"sqlite:///{tmp_path}/m.db"}, "trainer": {}})
    tracker = Tracker(cfg.tracking.uri, "t", str(tmp_path / "art"))
    parent, _ = tracker.parent_run("exp", "h", {}, resume=True)
    fold = tracker.nested_run(parent, "holdout")
    _Mean.fits = 0
    with pytest.raises(RuntimeError, match="simulated crash"):
        run_stages(cfg, _stages(crash_second=True), _Data(), 0, fold, tmp_path / "ck", resume=False, tracker=tracker)
    tracker.fail(fold)
    runs = tracker.stage_runs(fold)
    assert set(runs) == {"encoder", "ridge_position"}
    assert runs["encoder"].data.tags[COMPLETE_TAG] == "1" and runs["ridge_position"].info.status == "FAILED"

    # resumed (as the fold loop does: a new fold run beside the failed one): the stage runs of the interrupted
    # attempt move under it, none is duplicated; the finished stage is loaded (not refitted), its run untouched
    again = tracker.nested_run(parent, "holdout")
    out = run_stages(cfg, _stages(), _Data(), 0, again, tmp_path / "ck", resume=True, tracker=tracker)
    assert _Mean.fits == 2  # encoder once (first try), ridge once (resumed); the encoder was loaded
    assert out.runs == {s: r.info.run_id for s, r in runs.items()}
    assert np.allclose(out.predictions["ridge_position"][0]["pred"], 2.5)   # mean 1.5 + offset 1
    assert tracker.child_runs(fold) == []

    children = tracker.child_runs(again)
    assert len(children) == 2 and {c.data.tags[KIND_TAG] for c in children} == {"stage"}
    for c in children:
        assert c.data.tags[PARENT_TAG] == again and c.data.tags[COMPLETE_TAG] == "1" and c.info.status == "FINISHED"
        assert c.data.params["stage"] == c.data.tags[STAGE_TAG]
        assert c.data.params["hparams.offset"] == ("0.0" if c.data.tags[STAGE_TAG] == "encoder" else "1.0")
        assert "hparams.state" not in c.data.params                     # fitted state is no param
        assert [a.path for a in tracker.client.list_artifacts(c.info.run_id, "checkpoint")] == ["checkpoint/mean.pkl"]
    # the parent has the fold runs only: stage runs hang under the fold, not the experiment
    assert sorted(c.info.run_id for c in tracker.child_runs(parent)) == sorted([fold, again])
    # a fold run of another name does not take them over
    other = tracker.nested_run(parent, "other")
    assert tracker.stage_run(other, "encoder")[0] not in out.runs.values()


def test_suture_stage_metrics_are_the_methods_of_that_stage():
    m = {"rmse_comparison2": 1.0, "maxae_comparison2.v90": 2.0, "val/rmse_comparison2": 3.0, "rmse_proposed": 4.0,
         "rmse_ridge_position.Skin1.c1": 5.0, "view_distance.v90": 15.0, "n_test_recordings": 3}
    fam = SutureFamily()
    assert fam.stage_metrics("encoder", m) == {"rmse_comparison2": 1.0, "maxae_comparison2.v90": 2.0, "val/rmse_comparison2": 3.0}
    assert fam.stage_metrics("proposed", m) == {"rmse_proposed": 4.0}
    assert fam.stage_metrics("ridge_position", m) == {"rmse_ridge_position.Skin1.c1": 5.0}
    assert Family().stage_metrics("encoder", m) == {}          # the default: curves only
