"""The force-threshold baseline of the force-mode recogniser (the paper's Sec. 2.1: a safety
threshold on the current operating force, as in Jian et al.'s research): abnormal when the current
force is at or above ``threshold_n``. The threshold is fitted on training windows: the cut between
sorted distinct current-force values that maximises the balanced accuracy on them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from models.decision_cut import best_balanced_cut


def best_threshold(current: np.ndarray, labels: np.ndarray) -> tuple[float, float]:
    """(threshold N, balanced accuracy) of the rule ``current >= threshold``: ``models.decision_cut.best_balanced_cut``,
    the code that also tunes the force-mode CNN's cut on its probability."""
    return best_balanced_cut(current, labels)


class ThresholdForceMode:
    """abnormal = current force >= ``threshold_n`` (N)."""

    def __init__(self, threshold_n: float = float("inf"), train_balanced_accuracy: float = float("nan")) -> None:
        self.threshold_n = float(threshold_n)
        self.train_balanced_accuracy = float(train_balanced_accuracy)

    def fit(self, windows: np.ndarray, labels: np.ndarray) -> "ThresholdForceMode":
        """``windows`` (n, M) N (the last column the current value), ``labels`` (n,)."""
        self.threshold_n, self.train_balanced_accuracy = best_threshold(np.asarray(windows)[:, -1], labels)
        return self

    def predict(self, windows: np.ndarray) -> np.ndarray:
        """(n, M) -> (n,) 0 / 1."""
        return (np.asarray(windows)[:, -1] >= self.threshold_n).astype(np.int64)

    def predict_mode(self, window: np.ndarray) -> int:
        """One window (M,) -> 0 normal / 1 abnormal."""
        return int(float(np.asarray(window)[-1]) >= self.threshold_n)

    def save(self, path: str | Path) -> Path:
        from os import replace

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp")
        tmp.write_text(json.dumps({"threshold_n": self.threshold_n, "train_balanced_accuracy": self.train_balanced_accuracy}))
        replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "ThresholdForceMode":
        d = json.loads(Path(path).read_text())
        return cls(float(d["threshold_n"]), float(d.get("train_balanced_accuracy", float("nan"))))
