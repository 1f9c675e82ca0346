"""The closed-loop harness on a tiny fake study: common random numbers, records, nested mlflow runs per
condition, resuming after a crash (same tables and metrics, done episodes not rerun), traces rerun on
demand, and a generic module that names no family."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from pipelines.closed_loop import JOURNAL_NAME, ClosedLoopStudy, Episode, EpisodeKey, Traces, plan, require_checkpoint, run_episodes, run_study
from pipelines.tables import write_table
from pipelines.tracking import COMPLETE_TAG, FOLD_TAG, KIND_TAG, PARENT_TAG, Tracker

ROOT = Path(__file__).resolve().parents[2]


class Crash(RuntimeError):
    pass


class ShiftStudy(ClosedLoopStudy):
    """Each episode draws 20 normals from its seed and shifts them by the condition's policy (an offset)."""

    kind = "fake_study"
    conditions = ("plain", "shifted")
    subjects = ("A", "B", "C")
    reps = 2

    def __init__(self, fail_after: int | None = None, offset: float = 0.5) -> None:
        self.fail_after, self.offset = fail_after, offset
        self.ran: list[EpisodeKey] = []
        self.built: list[str] = []
        self.plotted: dict[str, np.ndarray] = {}

    def seed(self, subject: str, rep: int) -> int:
        return 1000 * "ABC".index(subject) + rep

    def policy(self, condition: str) -> float:
        self.built.append(condition)
        return self.offset if condition == "shifted" else 0.0

    def episode(self, key: EpisodeKey, policy: float) -> Episode:
        if self.fail_after is not None and len(self.ran) >= self.fail_after:
            raise Crash(f"crash before {key}")
        self.ran.append(key)
        draws = np.random.default_rng(key.seed).normal(size=20)
        score = draws + policy
        record = {"condition": key.condition, "subject": key.subject, "rep": key.rep, "seed": key.seed, "mean": np.float64(score.mean()),
                  "n_positive": np.int64((score > 0).sum()), "any_above_2": np.bool_((score > 2).any()), "first_draws": draws[:3]}
        return Episode(record, score)

    def keep_trace(self, key: EpisodeKey) -> bool:
        return (key.subject, key.rep) == ("A", 0)  # what the plots ask for

    def tables(self, frame: pd.DataFrame, out_dir: Path) -> dict[str, pd.DataFrame]:
        t = frame.groupby(["subject", "condition"])["mean"].mean().unstack().reset_index()
        write_table(t, out_dir / "table_mean")
        return {"table_mean": t}

    def plots(self, frame: pd.DataFrame, tables: dict[str, pd.DataFrame], traces: Traces, out_dir: Path) -> list[Path]:
        self.plotted = {c: traces(c, "A", 0) for c in self.conditions}
        return []

    def summary(self, frame: pd.DataFrame, tables: dict[str, pd.DataFrame]) -> dict[str, float]:
        return {f"mean.{c}": float(frame[frame.condition == c]["mean"].mean()) for c in self.conditions}

    def condition_metrics(self, condition: str, rows: pd.DataFrame) -> dict[str, float]:
        return {f"n_positive.{s}": float(g["n_positive"].sum()) for s, g in rows.groupby("subject")}

    def params(self) -> dict:
        return {"study": {"offset": self.offset, "draws": 20}}


@pytest.fixture(scope="module")
def db(tmp_path_factory) -> str:
    return f"sqlite:///{tmp_path_factory.mktemp('mlflow')}/mlflow.db"


def make_cfg(root: Path, db: str, **extra):
    return OmegaConf.create({"name": "fake_study", "dataset": {"family": "fake"}, "progress": False, **extra,
                             "paths": {"report_dir": str(root / "reports"), "metrics_file": str(root / "metrics.json"),
                                       "headline_file": str(root / "headline" / "metrics.json")},
                             "tracking": {"uri": db, "experiment": "test-closed-loop"}})


def outputs(root: Path) -> tuple[str, str]:
    return (root / "reports/table_mean.csv").read_text(), (root / "metrics.json").read_text()


def test_common_random_numbers_and_records():
    study = ShiftStudy()
    episodes = run_episodes(study, progress=False)
    frame = episodes.frame()
    assert [(k.subject, k.rep, k.condition) for k in plan(study)] == [(s, r, c) for s in "ABC" for r in range(2) for c in ("plain", "shifted")]
    assert len(frame) == 12 and list(frame.columns[:4]) == ["condition", "subject", "rep", "seed"]
    for (subject, rep), g in frame.groupby(["subject", "rep"]):
        assert g["seed"].nunique() == 1 and g["seed"].iloc[0] == study.seed(subject, rep)
        plain, shifted = g[g.condition == "plain"].iloc[0], g[g.condition == "shifted"].iloc[0]
        assert plain["first_draws"] == shifted["first_draws"]  # the same draws under both conditions
        assert shifted["mean"] == pytest.approx(plain["mean"] + 0.5)
    assert frame["seed"].nunique() == 6
    # records come back as JSON values: numpy scalars and arrays become Python ones
    assert frame["n_positive"].dtype == np.int64 and frame["any_above_2"].dtype == bool and isinstance(frame["first_draws"][0], list)
    assert study.built == ["plain", "shifted"]  # one policy per condition
    assert episodes.mask("shifted").sum() == 6


def test_episodes_in_two_processes_give_the_records_and_traces_of_one(tmp_path):
    one, two = run_episodes(ShiftStudy(), progress=False), run_episodes(ShiftStudy(), progress=False, workers=2)
    pd.testing.assert_frame_equal(one.frame(), two.frame())          # plan order, whatever order they finished in
    assert set(two.traces.kept) == set(one.traces.kept) and all(np.array_equal(two.traces.kept[k], v) for k, v in one.traces.kept.items())
    # the journal a two-process run writes resumes like any other: nothing is rerun
    from pipelines.closed_loop import EpisodeJournal
    journal = EpisodeJournal(tmp_path / JOURNAL_NAME, "fp", resume=True)
    run_episodes(ShiftStudy(), journal, progress=False, workers=2)
    again = ShiftStudy()
    run_episodes(again, EpisodeJournal(tmp_path / JOURNAL_NAME, "fp", resume=True), progress=False, workers=2)
    assert again.ran == []


@pytest.mark.slow
def test_parent_and_nested_runs_per_condition(tmp_path, db):
    study = ShiftStudy()
    result = run_study(study, make_cfg(tmp_path, db))
    assert json.loads((tmp_path / "metrics.json").read_text()) == result.summary
    assert not (tmp_path / "reports" / JOURNAL_NAME).exists()
    tracker = Tracker(db, "test-closed-loop")
    parent = tracker.client.get_run(result.run_id)
    assert parent.data.tags[KIND_TAG] == "fake_study" and parent.data.tags[COMPLETE_TAG] == "1"
    assert parent.data.tags["surgforce.family"] == "fake" and parent.data.tags["surgforce.experiment"] == "fake_study"
    assert parent.data.params["study.offset"] == "0.5"
    assert parent.data.metrics["mean.shifted"] == pytest.approx(result.summary["mean.shifted"])
    children = {c.data.tags[FOLD_TAG]: c for c in tracker.child_runs(result.run_id)}
    assert set(children) == {"plain", "shifted"}
    f = result.frame
    for cond, run in children.items():
        assert run.data.tags[PARENT_TAG] == result.run_id and run.data.tags[COMPLETE_TAG] == "1"
        assert run.data.metrics == {f"n_positive.{s}": float(f[(f.condition == cond) & (f.subject == s)]["n_positive"].sum()) for s in "ABC"}
    artifacts = {a.path for a in tracker.client.list_artifacts(result.run_id)}
    assert {"table_mean.csv", "table_mean.md"} <= artifacts and JOURNAL_NAME not in artifacts


def test_resume_after_crash_gives_the_same_outputs(tmp_path, db):
    whole = ShiftStudy()
    run_study(whole, make_cfg(tmp_path / "whole", db))

    root = tmp_path / "resumed"
    crashing = ShiftStudy(fail_after=5)
    with pytest.raises(Crash):
        run_study(crashing, make_cfg(root, db))
    journal = root / "reports" / JOURNAL_NAME
    assert len(journal.read_text().splitlines()) == 1 + 5  # header + the 5 episodes done
    assert not (root / "metrics.json").exists()

    resumed = ShiftStudy()
    result = run_study(resumed, make_cfg(root, db))
    keys = plan(resumed)
    assert resumed.ran[:7] == keys[5:]  # done episodes are not rerun ...
    assert resumed.ran[7:] == keys[:2]  # ... but for the two traces the plots ask for, which were not kept
    assert whole.ran == keys
    assert outputs(root) == outputs(tmp_path / "whole")
    # the plotted traces of episodes done before the crash are rerun and match the uninterrupted run's
    for cond in whole.conditions:
        np.testing.assert_array_equal(resumed.plotted[cond], whole.plotted[cond])
    assert not journal.exists()
    assert len(result.frame) == 12


def test_resume_false_and_another_config_start_afresh(tmp_path, db):
    with pytest.raises(Crash):
        run_study(ShiftStudy(fail_after=3), make_cfg(tmp_path, db))
    fresh = ShiftStudy()
    run_study(fresh, make_cfg(tmp_path, db, resume=False))
    assert fresh.ran == plan(fresh)  # every episode, once

    with pytest.raises(Crash):
        run_study(ShiftStudy(fail_after=3), make_cfg(tmp_path, db))
    other = ShiftStudy()
    run_study(other, make_cfg(tmp_path, db, study={"offset": 1.0}))  # another config: the journal is not used
    assert len(other.ran) == 12


def test_missing_checkpoint_names_its_experiment(tmp_path):
    with pytest.raises(FileNotFoundError, match="train it first: python train.py experiment=some_experiment"):
        require_checkpoint(tmp_path / "checkpoints/some_family/some_experiment/fold0/best.joblib", "detector checkpoint")
    assert require_checkpoint(Path(__file__)) == Path(__file__)


def test_generic_module_names_no_family():
    text = (ROOT / "pipelines/closed_loop.py").read_text().lower()
    words = ["scleral", "perforation", "palpation", "endovascular", "suture", "replay", "exploration", "guidewire", "detector"]
    assert [w for w in words if w in text] == []
    assert re.search(r"\bc[0-3]\b", text) is None
