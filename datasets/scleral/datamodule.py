"""Lightning DataModule of the scleral early-warning task: 500 ms force history -> future status."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import lightning as L
import numpy as np
from torch.utils.data import BatchSampler, DataLoader, RandomSampler, SequentialSampler

from datasets.normalization import fit_standardizer
from datasets.scleral.labels import force_magnitude, warning_labels
from datasets.store.reader import RecordingStore
from datasets.windows import WindowSet, WindowSpec, identity_collate, window_ends

FEATURES = ("Fx", "Fy", "|F|")


def ms_to_samples(ms: float, sample_rate_hz: float) -> int:
    """A duration in ms as a whole number of samples at ``sample_rate_hz``."""
    return int(round(float(ms) / 1000 * float(sample_rate_hz)))


@dataclass(frozen=True)
class WarningTaskSpec:
    """Sampling of the task, in samples of the 200 Hz stream (built from ms / Hz in the config)."""

    sample_rate_hz: float
    history: WindowSpec
    horizon: int
    threshold_mN: float
    fraction: float
    train_step: int
    eval_step: int

    def as_dict(self) -> dict:
        d = asdict(self)
        d["history"] = {"history": self.history.history, "stride": self.history.stride}
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "WarningTaskSpec":
        d = dict(d)
        d["history"] = WindowSpec(**d["history"])
        return cls(**d)

    @classmethod
    def from_config(cls, dataset_cfg) -> "WarningTaskSpec":
        fs = float(dataset_cfg.sample_rate_hz)
        w, lab = dataset_cfg.window, dataset_cfg.label
        stride = max(1, int(round(fs / float(w.input_rate_hz))))
        history = int(round(ms_to_samples(w.history_ms, fs) / stride))
        return cls(
            sample_rate_hz=fs,
            history=WindowSpec(history=history, stride=stride),
            horizon=ms_to_samples(lab.horizon_ms, fs),
            threshold_mN=float(lab.threshold_mN),
            fraction=float(lab.fraction),
            train_step=max(1, ms_to_samples(w.train_step_ms, fs)),
            eval_step=max(1, int(round(fs / float(w.eval_rate_hz)))),
        )


def scleral_features(force_mN: np.ndarray) -> np.ndarray:
    """(T, 2) force -> (T, 3) features Fx, Fy, |F| in mN."""
    return np.concatenate([force_mN, force_magnitude(force_mN)[:, None]], axis=1).astype(np.float32)


class ScleralWarningDataModule(L.LightningDataModule):
    """Windows of one fold. Training windows every ``train_step`` samples, evaluation windows every
    ``eval_step`` (the predictor rate); normalisation statistics from the training recordings."""

    def __init__(
        self,
        store: RecordingStore,
        train_ids: list[str],
        val_ids: list[str],
        test_ids: list[str],
        spec: WarningTaskSpec,
        batch_size: int = 500,
        shuffle: bool = False,
        num_workers: int = 0,
        eval_batch_size: int = 4096,
    ) -> None:
        super().__init__()
        self.store, self.spec = store, spec
        self.ids = {"train": list(train_ids), "val": list(val_ids), "test": list(test_ids)}
        self.batch_size, self.shuffle, self.num_workers = batch_size, shuffle, num_workers
        self.eval_batch_size = eval_batch_size
        self.sets: dict[str, WindowSet] = {}
        self.mean: np.ndarray | None = None
        self.std: np.ndarray | None = None

    def _loader(self, step: int):
        def load(rid: str):
            feats = scleral_features(self.store.read(rid, "force"))
            labels, _ = warning_labels(feats[:, 2], self.spec.threshold_mN, self.spec.horizon, self.spec.fraction)
            ends = window_ends(len(feats), self.spec.history, self.spec.horizon, step)
            return feats, labels.astype(np.float32), ends

        return load

    def setup(self, stage: str | None = None) -> None:
        if self.sets:
            return
        for split, step in (("train", self.spec.train_step), ("val", self.spec.eval_step), ("test", self.spec.eval_step)):
            if self.ids[split]:
                self.sets[split] = WindowSet(self.ids[split], self._loader(step), self.spec.history)
        if "train" in self.sets:
            self.mean, self.std = fit_standardizer(self.sets["train"].features)

    def magnitude(self, rec_id: str) -> np.ndarray:
        """|F| (T,) of one recording, mN, for the event metrics."""
        return force_magnitude(self.store.read(rec_id, "force"))

    def _dl(self, split: str, train: bool) -> DataLoader:
        ds = self.sets[split]
        sampler = RandomSampler(ds) if (train and self.shuffle) else SequentialSampler(ds)
        bs = self.batch_size if train else self.eval_batch_size
        return DataLoader(
            ds, batch_sampler=BatchSampler(sampler, bs, drop_last=False),
            collate_fn=identity_collate, num_workers=self.num_workers, persistent_workers=self.num_workers > 0,
        )

    def train_dataloader(self) -> DataLoader:
        return self._dl("train", True)

    def val_dataloader(self) -> DataLoader:
        return self._dl("val", False)

    def test_dataloader(self) -> DataLoader:
        return self._dl("test", False)

    def predict_dataloader(self) -> DataLoader:
        return self._dl("test", False)
