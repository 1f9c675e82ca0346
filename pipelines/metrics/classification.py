"""Multi-class metrics of per-sample predictions: per-class accuracy with counts (a table of
per-level results reports correct / total), confusion matrix, balanced accuracy."""

from __future__ import annotations

import numpy as np

from core.errors import ConfigError


def confusion(y_true: np.ndarray, y_pred: np.ndarray, n_classes: int) -> np.ndarray:
    """(n_classes, n_classes) counts, rows = true class, columns = predicted class."""
    y_true, y_pred = np.asarray(y_true, dtype=np.int64), np.asarray(y_pred, dtype=np.int64)
    if len(y_true) != len(y_pred):
        raise ConfigError(f"{len(y_true)} labels but {len(y_pred)} predictions")
    for name, y in (("labels", y_true), ("predictions", y_pred)):
        if len(y) and (y.min() < 0 or y.max() >= n_classes):
            raise ConfigError(f"{name} outside 0..{n_classes - 1}")
    return np.bincount(y_true * n_classes + y_pred, minlength=n_classes * n_classes).reshape(n_classes, n_classes)


def per_class_metrics(y_true: np.ndarray, y_pred: np.ndarray, n_classes: int = 3, prefix: str = "") -> dict[str, float]:
    """``acc_level<c>`` (recall of class c; NaN when the class is absent), ``correct_level<c>``,
    ``n_level<c>``, ``accuracy``, ``balanced_accuracy`` (mean recall over present classes),
    ``macro_f1`` and the confusion counts ``cm_<true>_<pred>``."""
    cm = confusion(y_true, y_pred, n_classes)
    out: dict[str, float] = {}
    recalls, f1s = [], []
    for c in range(n_classes):
        n, correct = int(cm[c].sum()), int(cm[c, c])
        predicted = int(cm[:, c].sum())
        recall = correct / n if n else float("nan")
        precision = correct / predicted if predicted else float("nan")
        out[f"{prefix}acc_level{c}"] = recall
        out[f"{prefix}correct_level{c}"] = float(correct)
        out[f"{prefix}n_level{c}"] = float(n)
        if n:
            recalls.append(recall)
            f1s.append(0.0 if not predicted or correct == 0 else 2 * precision * recall / (precision + recall))
        for p in range(n_classes):
            out[f"{prefix}cm_{c}_{p}"] = float(cm[c, p])
    total = int(cm.sum())
    out[f"{prefix}accuracy"] = float(np.trace(cm) / total) if total else float("nan")
    out[f"{prefix}balanced_accuracy"] = float(np.mean(recalls)) if recalls else float("nan")
    out[f"{prefix}macro_f1"] = float(np.mean(f1s)) if f1s else float("nan")
    return out


def confusion_from_metrics(metrics: dict[str, float], n_classes: int = 3, prefix: str = "") -> np.ndarray:
    """The confusion matrix back from ``cm_<i>_<j>`` metrics (e.g. logged in mlflow)."""
    return np.array([[metrics.get(f"{prefix}cm_{i}_{j}", 0.0) for j in range(n_classes)] for i in range(n_classes)], dtype=float)
