"""The force-threshold baseline of the force-mode recogniser (the paper's Sec. 2.1: a safety
threshold on the current operating force, as in Jian et al.'s research): abnormal when the current
force is at or above ``threshold_n``. The threshold is fitted on training windows: the cut between
sorted distinct current-force values that maximises the balanced accuracy on them."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np


def best_threshold(current: np.ndarray, labels: np.ndarray) -> tuple[float, float]:
    """(threshold N, balanced accuracy) maximising the mean of the recalls of normal (0) and
    abnormal (1) for the rule ``current >= threshold``; candidates are midpoints between distinct values."""
    current, labels = np.asarray(current, dtype=np.float64), np.asarray(labels, dtype=np.int64)
    if len(current) == 0 or len(np.unique(labels)) < 2:
        return float("inf") if (len(labels) == 0 or labels.max(initial=0) == 0) else float("-inf"), float("nan")
    order = np.argsort(current, kind="stable")
    x, y = current[order], labels[order]
    n1 = int(y.sum())
    n0 = len(y) - n1
    # cut before position i: predicted abnormal = x[i:]; recall1 = abnormal at >= cut, recall0 = normal below
    below_normal = np.concatenate([[0], np.cumsum(y == 0)])          # normals among x[:i]
    above_abnormal = n1 - np.concatenate([[0], np.cumsum(y == 1)])   # abnormals among x[i:]
    valid = np.r_[True, x[1:] > x[:-1], True]                        # cut only between distinct values
    score = np.where(valid, 0.5 * (below_normal / n0 + above_abnormal / n1), -1.0)
    i = int(np.argmax(score))
    if i == 0:
        thr = x[0] - 1e-9
    elif i == len(x):
        thr = x[-1] + 1e-9
    else:
        thr = 0.5 * (x[i - 1] + x[i])
    return float(thr), float(score[i])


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
