"""Lightning DataModule of one palpation fold: one item per recording (the whole sequence at the
common rate), inputs as the model variant asks (video features, IMU, Young's modulus)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader

from datasets.palpation.sequences import FeatureCache, Sequence, SequenceSpec, load_sequence
from datasets.store.errors import DataValidationError
from datasets.store.reader import RecordingStore


@dataclass(frozen=True)
class InputSpec:
    """Which inputs the model uses (an ablation variant switches one off)."""

    video: bool = True
    imu: bool = True
    modulus: bool = True


@lru_cache(maxsize=8)
def _store(path: str, mtime_ns: int) -> RecordingStore:
    from datasets.store.reader import open_store

    return open_store(path, validate=False)


@lru_cache(maxsize=4096)
def _cached_sequence(path: str, mtime_ns: int, rec_id: str, spec: SequenceSpec, with_frames: bool) -> Sequence:
    """Resampled sequences are kept per process: folds and variants of one run share them."""
    return load_sequence(_store(path, mtime_ns), rec_id, spec, with_frames)


def collate(items: list[dict]) -> dict[str, torch.Tensor]:
    """Pad sequences of different lengths; ``mask`` marks the valid steps."""
    T = max(len(it["y"]) for it in items)
    out: dict[str, torch.Tensor] = {}
    for key in ("video", "imu", "y"):
        if items[0].get(key) is None:
            out[key] = torch.zeros(len(items), T, 1)
            continue
        arr = np.zeros((len(items), T, items[0][key].shape[1]), dtype=np.float32)
        for i, it in enumerate(items):
            arr[i, : len(it[key])] = it[key]
        out[key] = torch.from_numpy(arr)
    mask = np.zeros((len(items), T), dtype=bool)
    for i, it in enumerate(items):
        mask[i, : len(it["y"])] = True
    out["mask"] = torch.from_numpy(mask)
    out["modulus"] = torch.tensor([it["modulus"] for it in items], dtype=torch.float32)
    out["rec"] = torch.tensor([it["rec"] for it in items], dtype=torch.long)
    return out


class PalpationDataModule(L.LightningDataModule):
    def __init__(self, store: RecordingStore, train_ids: list[str], val_ids: list[str], test_ids: list[str], spec: SequenceSpec,
                 inputs: InputSpec, backbone: str, weights: str, input_size: int, cache_dir: str, batch_size: int = 8,
                 progress: bool = True) -> None:
        super().__init__()
        self.store, self.spec, self.inputs = store, spec, inputs
        self.ids = {"train": list(train_ids), "val": list(val_ids), "test": list(test_ids)}
        self.backbone, self.weights, self.input_size, self.cache_dir = backbone, weights, input_size, cache_dir
        self.batch_size, self.progress = batch_size, progress
        self.items: dict[str, dict] = {}
        self.stats: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.video_dim = 0
        self.cache: FeatureCache | None = None

    @property
    def all_ids(self) -> list[str]:
        return [r for split in ("train", "val", "test") for r in self.ids[split]]

    def _check_inputs(self) -> None:
        man = self.store.manifest.set_index("recording_id")
        for rid in self.all_ids:
            row = man.loc[rid]
            for flag, column, what in ((self.inputs.video, "has_video", "video"), (self.inputs.imu, "has_imu", "IMU")):
                if flag and not bool(row.get(column, False)):
                    raise DataValidationError(str(self.store.path), f"the model needs {what} but this recording has none "
                                                                    f"(run the variant without it)", rid, column)
            if self.inputs.modulus and not np.isfinite(float(row.get("youngs_modulus_kpa", np.nan))):
                raise DataValidationError(str(self.store.path), "the model needs the Young's modulus but it was not measured "
                                                                "(run the variant without it)", rid, "youngs_modulus_kpa")

    def setup(self, stage: str | None = None) -> None:
        if self.items:
            return
        self._check_inputs()
        import os

        mtime = os.stat(self.store.path).st_mtime_ns
        if self.inputs.video:
            self.cache = FeatureCache(self.cache_dir, self.backbone, self.weights, self.input_size, self.store, self.spec.rate_hz)
        seqs = {}
        for rid in self.all_ids:
            need_frames = self.inputs.video and not self.cache.path(rid).exists()
            seqs[rid] = _cached_sequence(str(self.store.path), mtime, rid, self.spec, need_frames)
        feats = self.cache.fill(list(seqs.values()), self.progress) if self.cache else {}
        for i, rid in enumerate(self.all_ids):
            s = seqs[rid]
            self.items[rid] = {"video": feats.get(rid), "imu": s.imu if self.inputs.imu else None, "modulus": s.youngs_modulus,
                               "y": s.targets, "rec": i}
        self.video_dim = int(next(iter(feats.values())).shape[1]) if feats else 0
        train = [self.items[r] for r in (self.ids["train"] or self.ids["test"])]
        if self.inputs.video:
            v = np.concatenate([it["video"] for it in train])
            self.stats["video"] = (v.mean(0), np.maximum(v.std(0), 1e-6))
        if self.inputs.imu:
            m = np.concatenate([it["imu"] for it in train])
            self.stats["imu"] = (m.mean(0), np.maximum(m.std(0), 1e-6))
        ym = np.array([it["modulus"] for it in train], dtype=float)
        if self.inputs.modulus:
            self.stats["modulus"] = (np.array([ym.mean()]), np.array([max(ym.std(), 1e-6)]))

    def rec_ids(self, split: str) -> list[str]:
        return self.ids[split]

    def _dl(self, split: str, shuffle: bool) -> DataLoader:
        items = [self.items[r] for r in self.ids[split]]
        return DataLoader(items, batch_size=self.batch_size, shuffle=shuffle, collate_fn=collate)

    def train_dataloader(self) -> DataLoader:
        return self._dl("train", True)

    def val_dataloader(self) -> DataLoader:
        return self._dl("val", False)

    def predict_dataloader(self) -> DataLoader:
        return self._dl("test", False)
