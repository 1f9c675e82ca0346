"""Closed-loop study harness: conditions x subjects x repetitions on common random numbers.

A study (a subclass of ``ClosedLoopStudy``) names its conditions, subjects and number of repetitions,
gives the seed of each (subject, repetition) - shared by every condition, so that conditions differ
only by the policy in the loop - builds one policy per condition and runs one episode, which returns
a record (one row of the study's frame) and optionally a trace (large arrays a plot needs, kept in
memory only).

``run_study`` runs the episodes not done yet, journals each record atomically in the report folder
(a crashed run resumes from it: done episodes are not rerun), then calls the study's hooks for
tables, plots and summary metrics, writes the metrics JSON and logs an mlflow parent run (kind tag
``study.kind``) with one nested run per condition. The journal is removed once all of that is done,
so the next run of a finished study starts afresh.

Every record passes through its JSON form before it enters the frame, so a resumed run and an
uninterrupted one give the same frame, tables and metrics. A trace the plots ask for that this
process did not keep (its episode was done before a restart, or ``keep_trace`` said no) is made by
running that episode again: episodes must be deterministic given their key and policy.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from core.errors import ConfigError, MissingFileError
from core.files import atomic_write_text
from datasets.progress import bar_disabled
from pipelines.metrics_files import write_metrics
from pipelines.tracking import COMMIT_TAG, KIND_TAG, SIZE_TAG, config_hash, git_commit, tracker_from_config

log = logging.getLogger(__name__)

JOURNAL_NAME = "episodes.partial.jsonl"
# config keys that do not change what an episode computes (left out of the journal's fingerprint)
RUN_KEYS = ("resume", "tracking", "progress", "workers")


@dataclass(frozen=True)
class EpisodeKey:
    """One episode: ``condition`` for ``subject``'s repetition ``rep``, on the random stream ``seed``
    (the same for every condition of one (subject, rep): common random numbers)."""

    condition: str
    subject: str
    rep: int
    seed: int

    @property
    def cell(self) -> tuple[str, str, int]:
        return self.condition, self.subject, self.rep


@dataclass
class Episode:
    """What an episode gives: its record (a dict or dataclass of JSON-serialisable values, numpy
    scalars and arrays included) and an optional trace for plots (any object, never written)."""

    record: Any
    trace: Any = None


class ClosedLoopStudy(ABC):
    """What ``run_study`` asks of a study; everything but ``seed``, ``policy`` and ``episode`` has a default."""

    kind: str = "closed_loop"  # value of the mlflow kind tag of the parent run
    conditions: Sequence[str] = ()
    # the summary keys of the headline metrics file DVC shows (names or globs, pipelines/metrics_files.py);
    # empty: every key when at most 20
    headline_metrics: Sequence[str] = ()
    subjects: Sequence[str] = ()
    reps: int = 1

    @abstractmethod
    def seed(self, subject: str, rep: int) -> int:
        """The random stream of (subject, rep), shared by all conditions."""

    @abstractmethod
    def policy(self, condition: str) -> Any:
        """The policy of a condition (built once per run, when its first episode needs it)."""

    @abstractmethod
    def episode(self, key: EpisodeKey, policy: Any) -> Episode:
        """Run one episode; must depend only on ``key`` and ``policy`` (reset any policy state here)."""

    def keep_trace(self, key: EpisodeKey) -> bool:
        """Keep this episode's trace in memory for the plots (others are rerun when asked for)."""
        return False

    def fingerprint(self) -> Any:
        """What the episodes depend on beyond the config (e.g. checkpoint digests); JSON-serialisable."""
        return None

    def tables(self, frame: pd.DataFrame, out_dir: Path) -> dict[str, pd.DataFrame]:
        """Write the study's tables (and files) under ``out_dir``; return them by name."""
        return {}

    def plots(self, frame: pd.DataFrame, tables: dict[str, pd.DataFrame], traces: Traces, out_dir: Path) -> list[Path]:
        """Write plots under ``out_dir``; ``traces(condition, subject, rep)`` gives an episode's trace."""
        return []

    def summary(self, frame: pd.DataFrame, tables: dict[str, pd.DataFrame]) -> dict[str, float]:
        """Metrics of the whole study: the metrics JSON and the parent run's metrics."""
        return {}

    def condition_metrics(self, condition: str, rows: pd.DataFrame) -> dict[str, float]:
        """Metrics of one condition's nested run from its rows of the frame."""
        return {}

    def params(self) -> dict[str, Any]:
        """Params of the parent run (nested dicts are flattened)."""
        return {}

    def artifacts(self, out_dir: Path) -> list[Path]:
        """Files and folders logged with the parent run (the journal is never logged)."""
        return [out_dir]


def plan(study: ClosedLoopStudy) -> list[EpisodeKey]:
    """Every episode in run order: subject, then repetition, then condition (one seed per (subject, rep))."""
    if len(set(study.subjects)) != len(study.subjects) or len(set(study.conditions)) != len(study.conditions):
        raise ConfigError(f"subjects and conditions must be unique: {list(study.subjects)}, {list(study.conditions)}")
    keys = []
    for subject in study.subjects:
        for rep in range(int(study.reps)):
            seed = int(study.seed(subject, rep))
            keys.extend(EpisodeKey(c, subject, rep, seed) for c in study.conditions)
    return keys


def normalise_record(record: Any) -> dict[str, Any]:
    """A record as it reads back from JSON (dataclass -> dict, numpy -> Python, tuples -> lists)."""
    if dataclasses.is_dataclass(record) and not isinstance(record, type):
        record = dataclasses.asdict(record)
    return json.loads(json.dumps(dict(record), default=_json_default))


def _json_default(o: Any) -> Any:
    if isinstance(o, np.bool_):
        return bool(o)
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"episode record value of type {type(o).__name__} is not JSON-serialisable: {o!r}")


def file_digest(path: str | Path) -> str:
    """sha256 of a file's bytes (for ``fingerprint``: a retrained checkpoint invalidates the journal)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def require_checkpoint(path: str | Path, what: str = "checkpoint") -> Path:
    """``path`` if it exists; else an error that names the experiment writing it, read from a training
    run's ``<root>/checkpoints/<family>/<experiment>/<fold>/<file>`` layout (conf/train.yaml's ``paths.run_dir``)."""
    path = Path(path)
    if path.exists():
        return path
    parts = path.parts
    # <root>/checkpoints/<family>/<experiment>/<fold>/[<stage>/]<file>: the experiment is the second folder after
    # the last 'checkpoints'
    at = len(parts) - 1 - parts[::-1].index("checkpoints") if "checkpoints" in parts else -1
    hint = f"; train it first: python train.py experiment={parts[at + 2]}" if 0 <= at < len(parts) - 4 else ""
    raise MissingFileError(f"{what} {path} not found{hint}")


class EpisodeJournal:
    """Records of done episodes: a JSON-lines file, a header line with the study's fingerprint, then one
    line per episode (key and record), rewritten atomically after each episode. A journal with another
    fingerprint (config, checkpoints) is discarded."""

    def __init__(self, path: str | Path, fingerprint: str, resume: bool = True) -> None:
        self.path = Path(path)
        self.fingerprint = fingerprint
        if not resume:
            self.remove()
        self.entries: dict[EpisodeKey, dict[str, Any]] = self._load()

    def _load(self) -> dict[EpisodeKey, dict[str, Any]]:
        if not self.path.exists():
            return {}
        lines = self.path.read_text().splitlines()
        if not lines or json.loads(lines[0]).get("fingerprint") != self.fingerprint:
            log.info("%s belongs to another configuration; starting afresh", self.path)
            return {}
        entries = {}
        for line in lines[1:]:
            e = json.loads(line)
            entries[EpisodeKey(e["condition"], e["subject"], int(e["rep"]), int(e["seed"]))] = e["record"]
        log.info("resuming: %d episodes done in %s", len(entries), self.path)
        return entries

    def add(self, key: EpisodeKey, record: dict[str, Any]) -> None:
        self.entries[key] = record
        lines = [json.dumps({"fingerprint": self.fingerprint})]
        lines += [json.dumps({**dataclasses.asdict(k), "record": r}) for k, r in self.entries.items()]
        atomic_write_text(self.path, "\n".join(lines) + "\n")

    def remove(self) -> None:
        self.path.unlink(missing_ok=True)


class Policies:
    """The study's policies, each built on first use."""

    def __init__(self, study: ClosedLoopStudy) -> None:
        self.study = study
        self._built: dict[str, Any] = {}

    def __getitem__(self, condition: str) -> Any:
        if condition not in self._built:
            self._built[condition] = self.study.policy(condition)
        return self._built[condition]


@dataclass
class Traces:
    """``traces(condition, subject, rep)``: an episode's trace, kept from this run or made by rerunning it."""

    study: ClosedLoopStudy
    policies: Policies
    keys: dict[tuple[str, str, int], EpisodeKey]
    records: dict[EpisodeKey, dict[str, Any]]
    kept: dict[EpisodeKey, Any] = field(default_factory=dict)

    def __call__(self, condition: str, subject: str, rep: int = 0) -> Any:
        key = self.keys[(condition, subject, rep)]
        if key not in self.kept:
            ep = self.study.episode(key, self.policies[key.condition])
            if json.dumps(normalise_record(ep.record)) != json.dumps(self.records[key]):  # as text: NaN equals NaN
                log.warning("episode %s rerun for its trace gave another record: the episode is not deterministic", key)
            self.kept[key] = ep.trace
        return self.kept[key]


@dataclass
class EpisodeSet:
    """All episodes of a study in plan order: their keys, normalised records and traces."""

    keys: list[EpisodeKey]
    records: dict[EpisodeKey, dict[str, Any]]
    traces: Traces

    def frame(self) -> pd.DataFrame:
        """One row per episode (the study's record columns), in plan order."""
        return pd.DataFrame([self.records[k] for k in self.keys])

    def mask(self, condition: str) -> np.ndarray:
        """Rows of ``frame()`` that belong to ``condition``, shape (n_episodes,)."""
        return np.array([k.condition == condition for k in self.keys], dtype=bool)


def run_episodes(study: ClosedLoopStudy, journal: EpisodeJournal | None = None, progress: bool | None = None, workers: int = 1) -> EpisodeSet:
    """Run every planned episode not in ``journal`` (each new record is added to it at once).

    ``workers`` > 1 runs episodes in that many forked processes (each inherits the study, its networks
    and phantoms; an episode is a function of its key, so the records are those of one process, and
    the journal is written here in completion order, so a killed run resumes the same way)."""
    keys = plan(study)
    planned = set(keys)
    done = {k: r for k, r in (journal.entries if journal else {}).items() if k in planned}
    policies = Policies(study)
    records, kept = dict(done), {}
    todo = [k for k in keys if k not in done]
    bar = tqdm(desc=f"{study.kind} episodes", total=len(keys), initial=len(keys) - len(todo),
               disable=bar_disabled(progress))   # None: a bar on a terminal only
    for key, record, trace in _episode_results(study, policies, todo, int(workers)):
        records[key] = normalise_record(record)
        if journal is not None:
            journal.add(key, records[key])
        if trace is not None:
            kept[key] = trace
        bar.update(1)
    bar.close()
    return EpisodeSet(keys, records, Traces(study, policies, {k.cell: k for k in keys}, records, kept))


_FORKED: tuple[ClosedLoopStudy, Policies] | None = None   # the study a forked worker inherits


def _one_episode(study: ClosedLoopStudy, policies: Policies, key: EpisodeKey) -> tuple[EpisodeKey, dict[str, Any], Any]:
    ep = study.episode(key, policies[key.condition])
    return key, ep.record, (ep.trace if study.keep_trace(key) else None)


def _forked_episode(key: EpisodeKey) -> tuple[EpisodeKey, dict[str, Any], Any]:
    study, policies = _FORKED
    return _one_episode(study, policies, key)


def _episode_results(study: ClosedLoopStudy, policies: Policies, todo: list[EpisodeKey], workers: int):
    """(key, record, trace or None) of every key of ``todo``: in this process, or in ``workers`` forked ones."""
    if workers <= 1 or len(todo) < 2:
        for key in todo:
            yield _one_episode(study, policies, key)
        return
    import multiprocessing

    global _FORKED
    _FORKED = (study, policies)
    try:
        with multiprocessing.get_context("fork").Pool(min(workers, len(todo))) as pool:
            yield from pool.imap_unordered(_forked_episode, todo)
    finally:
        _FORKED = None


@dataclass
class StudyResult:
    """A finished study: its frame, tables, summary metrics, mlflow parent run id and episodes."""

    frame: pd.DataFrame
    tables: dict[str, pd.DataFrame]
    summary: dict[str, float]
    run_id: str
    episodes: EpisodeSet


def run_study(study: ClosedLoopStudy, cfg: DictConfig) -> StudyResult:
    """Episodes (resumed from the journal unless ``cfg.resume`` is false; in ``cfg.workers`` processes) -> tables, plots, summary ->
    ``cfg.paths.metrics_file`` -> mlflow (``cfg.tracking``, run name ``cfg.paths.run_key``)."""
    out = Path(cfg.paths.report_dir)
    out.mkdir(parents=True, exist_ok=True)
    container = OmegaConf.to_container(cfg, resolve=True)
    journal = EpisodeJournal(out / JOURNAL_NAME, study_fingerprint(container, study), resume=bool(cfg.get("resume", True)))
    episodes = run_episodes(study, journal, progress=cfg.get("progress"), workers=int(cfg.get("workers", 1)))
    frame = episodes.frame()
    tables = study.tables(frame, out)
    study.plots(frame, tables, episodes.traces, out)
    summary = study.summary(frame, tables)
    write_metrics(cfg.paths.metrics_file, summary, study.headline_metrics, headline_file=cfg.paths.headline_file)
    run_id = log_study(study, cfg, container, episodes, frame, summary, exclude=journal.path)
    journal.remove()
    return StudyResult(frame, tables, summary, run_id, episodes)


def study_fingerprint(container: dict[str, Any], study: ClosedLoopStudy) -> str:
    """Hash of the resolved config (less ``RUN_KEYS``) and the study's own fingerprint."""
    return config_hash({"config": {k: v for k, v in container.items() if k not in RUN_KEYS}, "study": study.fingerprint()})


def log_study(study: ClosedLoopStudy, cfg: DictConfig, container: dict[str, Any], episodes: EpisodeSet, frame: pd.DataFrame,
              summary: dict[str, float], exclude: Path | None = None) -> str:
    """Parent run (kind ``study.kind``, the study's params, summary and artifacts), one nested run per condition."""
    tracker = tracker_from_config(cfg)
    tags = {"surgforce.experiment": str(cfg.name), COMMIT_TAG: git_commit()}
    if cfg.get("size") is not None:
        tags[SIZE_TAG] = str(cfg.size)
    family = OmegaConf.select(cfg, "dataset.family")
    if family is not None:
        tags = {"surgforce.family": str(family), **tags}
    run_key = str(OmegaConf.select(cfg, "paths.run_key") or cfg.name)   # <name>/<overrides> for a sweep job
    parent, _ = tracker.parent_run(run_key, config_hash(container), {**tags, "surgforce.run_key": run_key}, resume=False)
    try:
        tracker.set_tags(parent, {KIND_TAG: study.kind})
        tracker.log_params(parent, study.params())
        for condition in study.conditions:
            run = tracker.nested_run(parent, condition)
            tracker.log_metrics(run, study.condition_metrics(condition, frame[episodes.mask(condition)]))
            tracker.complete(run)
        tracker.log_metrics(parent, summary)
        tracker.log_artifacts(parent, study.artifacts(Path(cfg.paths.report_dir)), exclude=exclude)
        tracker.complete(parent)
    except BaseException:
        tracker.fail(parent)
        raise
    return parent
