"""Lightning DataModule of the scleral early-warning task: 500 ms force history -> future status.

The sample rate is the store's (``datasets.scleral.rates``): every setting in ms (history,
horizon, training step; the event scoring's look-back, merge gap and reaction time) is converted to
samples at that rate, so a 2 kHz interrogator log gets 500 ms windows of 1000 samples.
"""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from typing import Any

import lightning as L
import numpy as np
from torch.utils.data import DataLoader, RandomSampler, SequentialSampler

from core.errors import ConfigError, DataValidationError
from datasets.normalization import fit_standardizer
from datasets.scleral.labels import force_magnitude, warning_labels
from datasets.scleral.rates import ms_to_samples, same_rate, store_sample_rate, task_sample_rate
from datasets.store.reader import RecordingStore
from datasets.windows import WindowSet, WindowSpec, identity_collate, window_ends

log = logging.getLogger(__name__)

FEATURES = ("Fx", "Fy", "|F|")
# Privileged simulator inputs an oracle (a ceiling, not deployable) may add to its input
# (``dataset.privileged_channels``): name -> (store channel, its columns). sim_state's columns: lapse time
# left (s), lapse drift vx, vy (mm/s), pivot misalignment ex, ey (mm), its slow creep part cx, cy (mm).
# A real recording has none.
PRIVILEGED_CHANNELS = {
    "sim_state": ("sim_state", (0, 1, 2, 3, 4, 5, 6)),
    "sim_lapse": ("sim_state", (0, 1, 2)),
    "sim_misalignment": ("sim_state", (3, 4)),
    "sim_creep": ("sim_state", (5, 6)),
}


@dataclass(frozen=True)
class WarningTaskSpec:
    """Sampling of the task in samples of the store's stream (built from ms / Hz in the config and
    the store's sample rate): ``history`` (steps x stride samples), ``horizon``, ``train_step`` and
    ``eval_step`` in samples; ``threshold_mN`` in mN; ``fraction`` of the horizon; ``privileged``:
    simulator channels appended to the force features (an oracle's; empty for every deployable model)."""

    sample_rate_hz: float
    history: WindowSpec
    horizon: int
    threshold_mN: float
    fraction: float
    train_step: int
    eval_step: int
    privileged: tuple[str, ...] = ()

    @property
    def n_features(self) -> int:
        """Input channels per history step: Fx, Fy, |F| and the privileged channels' widths."""
        return len(FEATURES) + sum(len(PRIVILEGED_CHANNELS[c][1]) for c in self.privileged)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["history"] = {"history": self.history.history, "stride": self.history.stride}
        d["privileged"] = list(self.privileged)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "WarningTaskSpec":
        d = dict(d)
        d["history"] = WindowSpec(**d["history"])
        d["privileged"] = tuple(d.get("privileged") or ())
        return cls(**d)

    @classmethod
    def from_config(cls, dataset_cfg: Any, sample_rate_hz: float | None = None) -> "WarningTaskSpec":
        """The spec at ``sample_rate_hz`` (Hz; default the config's ``sample_rate_hz``, which is
        null unless set: use ``for_store`` to take the store's rate)."""
        fs = sample_rate_hz if sample_rate_hz is not None else dataset_cfg.get("sample_rate_hz")
        if fs is None:
            raise ConfigError("the scleral task's sample rate comes from the store (WarningTaskSpec.for_store); "
                             "dataset.sample_rate_hz is null")
        fs = float(fs)
        w, lab = dataset_cfg.window, dataset_cfg.label
        stride = max(1, int(round(fs / float(w.input_rate_hz))))
        if not same_rate(fs / stride, float(w.input_rate_hz), 0.02):
            log.warning("window.input_rate_hz=%g is not a whole fraction of the %g Hz stream: the history is sampled every %d samples (%.4g Hz)",
                        float(w.input_rate_hz), fs, stride, fs / stride)
        privileged = tuple(str(c) for c in (dataset_cfg.get("privileged_channels") or ()))
        unknown = [c for c in privileged if c not in PRIVILEGED_CHANNELS]
        if unknown:
            raise ConfigError(f"dataset.privileged_channels: {unknown} unknown; valid: {sorted(PRIVILEGED_CHANNELS)}")
        history = int(round(ms_to_samples(w.history_ms, fs) / stride))
        horizon = ms_to_samples(lab.horizon_ms, fs)
        if history < 1 or horizon < 1:
            raise ConfigError(f"at {fs:g} Hz, window.history_ms={w.history_ms} and label.horizon_ms={lab.horizon_ms} give {history} history "
                             f"step(s) of {stride} samples and a horizon of {horizon} samples: both must be at least 1")
        return cls(
            sample_rate_hz=fs,
            history=WindowSpec(history=history, stride=stride),
            horizon=horizon,
            threshold_mN=float(lab.threshold_mN),
            fraction=float(lab.fraction),
            train_step=max(1, ms_to_samples(w.train_step_ms, fs)),
            eval_step=max(1, int(round(fs / float(w.eval_rate_hz)))),
            privileged=privileged,
        )

    @classmethod
    def for_store(cls, dataset_cfg: Any, store: RecordingStore) -> "WarningTaskSpec":
        """The spec at the store's sample rate (``task_sample_rate``: a contradicting config is refused)."""
        return cls.from_config(dataset_cfg, task_sample_rate(dataset_cfg, store))


def refuse_oracle(spec: WarningTaskSpec, source: object, action: str) -> None:
    """Refuse to ``action`` a predictor whose inputs include privileged simulator state (an oracle)."""
    if spec.privileged:
        raise ConfigError(f"{source} is an oracle (its input includes the simulator's privileged {', '.join(spec.privileged)}, "
                         f"not deployable): it cannot {action}; use a deployable model's checkpoint")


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

    def features(self, rec_id: str) -> np.ndarray:
        """(T, n_features) float32: Fx, Fy, |F| (mN), then the spec's privileged simulator channels
        of the same recording (an oracle's input); a recording without one is refused."""
        feats = scleral_features(self.store.read(rec_id, "force"))
        extra = []
        for name in self.spec.privileged:
            ch, cols = PRIVILEGED_CHANNELS[name]
            if not self.store.has_channel(rec_id, ch):
                raise DataValidationError(str(self.store.path), f"the oracle reads the simulator's privileged channel '{ch}'; this "
                                          "recording has none (a real recording has no oracle)", recording=rec_id, field=ch)
            extra.append(np.asarray(self.store.read(rec_id, ch), dtype=np.float32).reshape(len(feats), -1)[:, list(cols)])
        return np.concatenate([feats, *extra], axis=1) if extra else feats

    def _loader(self, step: int):
        def load(rid: str):
            feats = self.features(rid)
            labels, _ = warning_labels(feats[:, 2], self.spec.threshold_mN, self.spec.horizon, self.spec.fraction)
            ends = window_ends(len(feats), self.spec.history, self.spec.horizon, step)
            return feats, labels.astype(np.float32), ends

        return load

    def setup(self, stage: str | None = None) -> None:
        if self.sets:
            return
        ids = [r for split in ("train", "val", "test") for r in self.ids[split]]
        if ids:
            rate = store_sample_rate(self.store, ids)
            if not same_rate(rate, self.spec.sample_rate_hz):
                raise DataValidationError(str(self.store.path), f"the task's windows are in samples of a {self.spec.sample_rate_hz:g} Hz stream "
                                          f"(e.g. a checkpoint trained at that rate), the store's recordings are at {rate:g} Hz", field="rate_hz")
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
        # batch_size + sampler, not a batch_sampler: under DDP Lightning swaps the sampler for a distributed
        # one and keeps batch_size (a plain BatchSampler it drops, and every step got one window)
        return DataLoader(
            ds, batch_size=bs, sampler=sampler,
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
