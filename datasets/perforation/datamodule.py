"""Data of one perforation fold: front end fitted on the training demonstrations, per-sample
features and risk levels of the pre-perforation samples, as arrays (SVM) or history windows
(Lightning classifiers).

Recordings without a perforation (``labels.is_perforated`` false: the importer's event-free
recordings) have no f_p and so no risk level: every sample of theirs is labelled ``EVENT_FREE``
over the whole trace. They are left out of the training and validation samples (``arrays`` without
``include_event_free``, the train / val window sets) and of the per-level metrics, and are kept in
the test samples (``arrays(..., include_event_free=True)``, the test window set), where a level 2
on them is a false alarm. Their contact samples still inform the impedance prior of the front end.

An imported store may flag attempts as excluded (a force sensor clipping there, with the importer's
``saturation.action: exclude``): their samples carry a negative id in the ``attempt`` channel. They
stay in the stream (the filters run over them) but give no training, validation or test sample and
do not enter the front-end fit. A store without the channel (the simulator's) excludes nothing."""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass, replace

import lightning as L
import numpy as np
from torch.utils.data import DataLoader, RandomSampler, SequentialSampler

from core.errors import ConfigError, DataValidationError
from datasets.normalization import fit_standardizer
from datasets.perforation.frontend import FEATURES, FrontEnd, FrontEndParams, fit_front_end
from datasets.perforation.labels import EVENT_FREE, is_perforated, pre_perforation, risk_levels
from datasets.store.reader import RecordingStore
from datasets.windows import WindowSet, WindowSpec, identity_collate

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class RiskTaskSpec:
    """Labelling and sampling of the risk task (samples of the 1 kHz stream)."""

    alpha_1: float = 0.2
    alpha_2: float = 0.4
    history: int = 1          # steps of feature history a classifier sees (1 = the current sample)
    history_stride: int = 1   # samples between history steps
    train_step: int = 1       # one training sample / window every train_step samples
    eval_step: int = 1        # evaluate every eval_step samples (1 = every sample, as the paper)
    val_step: int = 1         # validation samples (early stopping, the SVM grid) every val_step samples

    def step(self, split: str) -> int:
        """Samples between the samples of ``split`` (train / val / test)."""
        return {"train": self.train_step, "val": self.val_step}.get(split, self.eval_step)

    def as_dict(self) -> dict:
        return asdict(self)

    @property
    def window(self) -> WindowSpec:
        return WindowSpec(self.history, self.history_stride)


@dataclass
class RecordingFeatures:
    """One recording's pre-perforation part (the whole trace when it never perforates): features
    (T, 7: ``FEATURES``) offline (smoother) and online (forward filter), levels (T,) from the smoothed force
    (``EVENT_FREE`` everywhere, and f_p NaN, for an event-free recording)."""

    features: np.ndarray
    online: np.ndarray
    levels: np.ndarray
    f_p: float
    perforated: bool = True
    keep: np.ndarray | None = None   # (T,) bool: samples outside excluded attempts; None = all

    def kept(self, idx: np.ndarray) -> np.ndarray:
        """The sample indices ``idx`` outside excluded attempts."""
        return idx if self.keep is None else idx[self.keep[idx]]


class PerforationDataModule(L.LightningDataModule):
    """Fold data. ``front_end`` holds the impedance prior and RLS scales fitted on the training
    recordings; ``arrays(split)`` gives (X, y, rec, t) of every ``step``-th labelled sample, with the
    features of ``train_features``; ``online=True`` gives the forward-filter features instead."""

    def __init__(
        self, store: RecordingStore, train_ids: list[str], val_ids: list[str], test_ids: list[str], spec: RiskTaskSpec,
        front_end: FrontEndParams, fit_impedance: bool = True, fit_scale: bool = True, contact_force_N: float = 0.3,
        batch_size: int = 512, eval_batch_size: int = 8192, num_workers: int = 0, train_features: str = "smoother",
        fit_rest_plane: bool = True,
    ) -> None:
        super().__init__()
        if train_features not in ("smoother", "filter"):
            raise ConfigError(f"train_features must be 'smoother' or 'filter', got {train_features!r}")
        # 'smoother': the paper (train and evaluate on RTS-smoothed features); 'filter': forward-filter
        # features throughout, the ones the online detector computes
        self.train_features = train_features
        self.store, self.spec = store, spec
        self.ids = {"train": list(train_ids), "val": list(val_ids), "test": list(test_ids)}
        self.base_front_end = front_end
        self.fit_impedance, self.fit_scale, self.contact_force_N = fit_impedance, fit_scale, contact_force_N
        self.fit_rest_plane = fit_rest_plane
        self.batch_size, self.eval_batch_size, self.num_workers = batch_size, eval_batch_size, num_workers
        self.front_end: FrontEndParams | None = None
        self.recordings: dict[str, RecordingFeatures] = {}
        self.sets: dict[str, WindowSet] = {}
        self.mean: np.ndarray | None = None
        self.std: np.ndarray | None = None

    def manifest_row(self, rid: str) -> dict:
        """The store manifest's row of recording ``rid`` (column -> value)."""
        return self.store.manifest.set_index("recording_id").loc[rid].to_dict()

    def _keep(self, rid: str) -> np.ndarray | None:
        """(T,) bool of the samples outside excluded attempts (``attempt`` < 0), or None when the
        recording has no attempt channel or excludes nothing."""
        if not self.store.has_channel(rid, "attempt"):
            return None
        keep = self.store.read(rid, "attempt") > 0
        return None if keep.all() else keep

    def _raw(self, rid: str) -> tuple[np.ndarray, np.ndarray, int, float, bool]:
        """(force (T,), depth (T,), perforation index, f_p (N; NaN when event-free), perforated)."""
        row = self.manifest_row(rid)
        n = int(row["perforation_index"])
        force, depth = self.store.read(rid, "force"), self.store.read(rid, "depth")
        if not 0 < n <= len(force):
            raise DataValidationError(str(self.store.path), f"perforation_index {n} outside 1..{len(force)}", rid, "perforation_index")
        if not is_perforated(row):
            return force, depth, len(force), float("nan"), False
        if not float(row["f_p"]) > 0:
            raise DataValidationError(str(self.store.path), f"f_p is {row['f_p']} (must be > 0)", rid, "f_p")
        return force, depth, n, float(row["f_p"]), True

    def perforated_ids(self, split: str) -> list[str]:
        """The recordings of ``split`` with a perforation (those with risk levels), in order."""
        return [r for r in self.ids[split] if self.recordings[r].perforated]

    def event_free_ids(self, split: str) -> list[str]:
        """The recordings of ``split`` that never perforate, in order."""
        return [r for r in self.ids[split] if not self.recordings[r].perforated]

    def setup(self, stage: str | None = None) -> None:
        if self.recordings:
            return
        fs = {float(self.manifest_row(r)["sample_rate_hz"]) for split in self.ids.values() for r in split}
        if len(fs) > 1:
            raise DataValidationError(str(self.store.path), f"recordings of one fold have different sample rates {sorted(fs)}", field="sample_rate_hz")
        base = replace(self.base_front_end, sample_rate_hz=fs.pop()) if fs else self.base_front_end
        raws = {rid: self._raw(rid) for split in self.ids.values() for rid in split}
        keeps = {rid: self._keep(rid) for rid in raws}
        fit_on = self.ids["train"] or self.ids["test"]
        pre = [seg for r in fit_on for seg in _kept_segments(raws[r][0][: raws[r][2]], raws[r][1][: raws[r][2]], keeps[r])]
        if self.ids["train"]:
            self.front_end = fit_front_end(base, pre, self.contact_force_N, self.fit_impedance, self.fit_scale, self.fit_rest_plane)
        else:
            self.front_end = base
        fe = FrontEnd(self.front_end)
        for rid, (force, depth, n, f_p, perforated) in raws.items():
            # Offline, the smoother runs over the samples before the tear only: its backward pass would
            # otherwise pull the last pre-perforation forces towards the drop. Online, the forward
            # filter runs over the whole stream (it is causal, so the cut changes nothing before it).
            feats = fe.features(force[:n], depth[:n], smooth=True)
            online = fe.features(force, depth, smooth=False)[pre_perforation(len(force), n)]
            if perforated:
                levels = risk_levels(feats[:, 0], f_p, self.spec.alpha_1, self.spec.alpha_2)
            else:
                levels = np.full(n, EVENT_FREE, dtype=np.int64)
            keep = None if keeps[rid] is None else keeps[rid][:n]
            self.recordings[rid] = RecordingFeatures(feats.astype(np.float32), online.astype(np.float32), levels, f_p, perforated, keep)
        for split in ("train", "val", "test"):
            # train / val: labelled recordings only; test: all of them (event-free ones measure false alarms)
            ids = self.ids[split] if split == "test" else self.perforated_ids(split)
            if ids:
                self.sets[split] = WindowSet(ids, self._loader(self.spec.step(split), online=self.train_features == "filter"), self.spec.window)
        if "train" in self.sets:
            self.mean, self.std = fit_standardizer(self.sets["train"].features)

    def _loader(self, step: int, online: bool):
        span = self.spec.window.span

        def load(rid: str):
            r = self.recordings[rid]
            x = r.online if online else r.features
            # windows need a full history: the first span - 1 samples are padded with the first one
            padded = np.concatenate([np.repeat(x[:1], span - 1, axis=0), x]) if span > 1 else x
            labels = np.concatenate([np.full(span - 1, -1), r.levels]).astype(np.float32) if span > 1 else r.levels.astype(np.float32)
            ends = np.arange(span - 1, len(padded), step, dtype=np.int64)
            if r.keep is not None:
                ends = ends[r.keep[ends - (span - 1)]]
            return padded, labels, ends

        return load

    def arrays(self, split: str, online: bool = False, step: int | None = None,
               include_event_free: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(X (N, 7: ``FEATURES``), y (N,), recording index into ``ids[split]`` (N,), sample index (N,)) of every
        ``step``-th sample of the recordings with a perforation, and with ``include_event_free`` of
        the event-free ones too (y = ``EVENT_FREE``)."""
        if step is None:
            step = self.spec.step(split)
        X, y, rec, t = [np.zeros((0, len(FEATURES)), np.float32)], [np.zeros(0, np.int64)], [np.zeros(0, np.int64)], [np.zeros(0, np.int64)]
        for i, rid in enumerate(self.ids[split]):
            r = self.recordings[rid]
            if not (r.perforated or include_event_free):
                continue
            idx = r.kept(np.arange(0, len(r.levels), step))
            X.append((r.online if (online or self.train_features == "filter") else r.features)[idx])
            y.append(r.levels[idx])
            rec.append(np.full(len(idx), i))
            t.append(idx)
        return np.concatenate(X), np.concatenate(y), np.concatenate(rec), np.concatenate(t)

    def _dl(self, ds: WindowSet, train: bool) -> DataLoader:
        sampler = RandomSampler(ds) if train else SequentialSampler(ds)
        # batch_size + sampler (not a batch_sampler): under DDP Lightning swaps in a distributed sampler and keeps the batch size
        return DataLoader(ds, batch_size=self.batch_size if train else self.eval_batch_size, sampler=sampler,
                          collate_fn=identity_collate, num_workers=self.num_workers, persistent_workers=self.num_workers > 0)

    def train_dataloader(self) -> DataLoader:
        return self._dl(self.sets["train"], True)

    def val_dataloader(self) -> DataLoader:
        """The validation windows; when every validation recording of the fold is event-free (none has
        a level) the training windows, as a fold without validation recordings monitors its training
        loss (warned; never a test recording)."""
        if "val" not in self.sets and self.ids["val"] and "train" in self.sets:
            log.warning("every validation recording of this fold is event-free (%s): early stopping and the checkpoint monitor "
                        "see the training recordings", ", ".join(self.ids["val"]))
            return self._dl(self.sets["train"], False)
        return self._dl(self.sets["val"], False)

    def predict_dataloader(self) -> DataLoader:
        return self._dl(self.sets["test"], False)


def _kept_segments(force: np.ndarray, depth: np.ndarray, keep: np.ndarray | None) -> list[tuple[np.ndarray, np.ndarray]]:
    """[(force, depth)] of the runs of kept samples (the whole recording when ``keep`` is None), so
    the front-end fit never differences across an excluded attempt."""
    if keep is None:
        return [(force, depth)]
    k = keep[: len(force)].astype(np.int8)
    edges = np.diff(np.concatenate([[0], k, [0]]))
    return [(force[s:e], depth[s:e]) for s, e in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True) if e - s > 1]


__all__ = ["FEATURES", "PerforationDataModule", "RiskTaskSpec", "RecordingFeatures"]
