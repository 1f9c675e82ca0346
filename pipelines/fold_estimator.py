"""What the fold loop asks of a model that is not a Lightning module (a scikit-learn estimator with
its own fitting): fit on the fold's data, predict its test recordings, save and load itself."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class FoldEstimator(Protocol):
    checkpoint_name: str  # file name of the saved model inside the fold's checkpoint folder

    def fit_fold(self, dm: Any) -> None:
        """Fit on the training split of a set-up datamodule."""

    def predict_fold(self, dm: Any) -> list[dict[str, Any]]:
        """Predictions of the test split, in the family's prediction format."""

    def save(self, path: str | Path) -> Path: ...

    @classmethod
    def load(cls, path: str | Path) -> "FoldEstimator": ...
