"""The tiny family's two models: a small network (Lightning) and a ridge regression (FoldEstimator)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import joblib
import lightning as L
import torch
from sklearn.linear_model import Ridge
from torch import nn


class TinyNet(L.LightningModule):
    """x (B, 1) -> y (B,): one hidden layer, MSE, Adam."""

    def __init__(self, hidden: int = 8, lr: float = 1e-2) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.net = nn.Sequential(nn.Linear(1, hidden), nn.Tanh(), nn.Linear(hidden, 1))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x).squeeze(-1)

    def training_step(self, batch, batch_idx):
        loss = nn.functional.mse_loss(self(batch[0]), batch[1])
        self.log("train_loss", loss, on_step=False, on_epoch=True)
        return loss

    def validation_step(self, batch, batch_idx):
        self.log("val_loss", nn.functional.mse_loss(self(batch[0]), batch[1]), on_epoch=True)

    def predict_step(self, batch, batch_idx):
        return {"pred": self(batch[0]), "y": batch[1], "rec": batch[2]}

    def configure_optimizers(self):
        return torch.optim.Adam(self.parameters(), lr=self.hparams.lr)


class RidgeStage:
    """Ridge regression of y on [x, encoder(x)]; ``TINY_CRASH_STAGE=ridge`` makes it fail (the resume test)."""

    checkpoint_name = "best.joblib"

    def __init__(self, alpha: float = 1.0) -> None:
        self.model = Ridge(alpha=alpha)

    def fit_fold(self, dm: Any) -> None:
        if os.environ.get("TINY_CRASH_STAGE") == "ridge":
            raise RuntimeError("TINY_CRASH_STAGE=ridge: simulated crash in stage 'ridge'")
        X, y, _ = dm.arrays("train")
        self.model.fit(X, y)

    def predict_fold(self, dm: Any) -> list[dict[str, Any]]:
        X, y, rec = dm.arrays("test")
        return [{"pred": self.model.predict(X), "y": y, "rec": rec}]

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        joblib.dump(self.model, tmp)
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "RidgeStage":
        stage = cls()
        stage.model = joblib.load(path)
        return stage
