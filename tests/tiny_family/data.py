"""The tiny family's datamodules: samples of the fold's recordings (stage 1), and the same samples
with the fitted encoder's output as a feature (stage 2)."""

from __future__ import annotations

from typing import Any

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, TensorDataset

from datasets.store.reader import RecordingStore


class TinyDataModule(L.LightningDataModule):
    """Batches (x (B, 1), y (B,)) of every sample; ``arrays(split)`` gives them as numpy."""

    def __init__(self, store: RecordingStore, train: list[str], val: list[str], test: list[str], batch_size: int = 64) -> None:
        super().__init__()
        self.store, self.batch_size = store, batch_size
        self.ids = {"train": list(train), "val": list(val), "test": list(test)}

    def arrays(self, split: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x (N, 1), y (N,), recording index (N,) of the split's samples."""
        xs, ys, rs = [], [], []
        for i, rid in enumerate(self.ids[split]):
            x, y = self.store.read(rid, "x"), self.store.read(rid, "y")
            xs.append(x), ys.append(y), rs.append(np.full(len(x), i))
        return np.concatenate(xs)[:, None].astype(np.float32), np.concatenate(ys).astype(np.float32), np.concatenate(rs)

    def _loader(self, split: str, shuffle: bool) -> DataLoader:
        x, y, r = self.arrays(split)
        return DataLoader(TensorDataset(torch.from_numpy(x), torch.from_numpy(y), torch.from_numpy(r)), batch_size=self.batch_size, shuffle=shuffle)

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", False)

    def predict_dataloader(self) -> DataLoader:
        return self._loader("test", False)


class EncodedData:
    """Stage 2's data: [x, encoder(x)] per sample, from the frozen stage-1 network."""

    def __init__(self, base: TinyDataModule, encoder: Any) -> None:
        self.base, self.encoder, self.ids = base, encoder.eval(), base.ids

    def arrays(self, split: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        x, y, r = self.base.arrays(split)
        with torch.inference_mode():
            z = self.encoder(torch.from_numpy(x)).numpy()
        return np.concatenate([x, z[:, None]], axis=1), y, r
