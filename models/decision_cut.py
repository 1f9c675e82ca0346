"""Decision cuts of a score, chosen on labelled (validation) samples: the one code path that tunes a
trained classifier's cut and a trivial baseline's threshold, so both are chosen the same way.

- ``best_f1_cut``: a binary cut with the best F1 over quantiles of the scores (the warning families);
- ``best_balanced_cut``: the exact binary cut with the best balanced accuracy (midpoints between
  distinct scores; the rule is ``score >= cut``);
- ``best_class_offsets``: additive offsets of per-class log-probabilities (class 0 fixed at 0) with
  the best balanced accuracy, the multi-class analogue of a cut (``argmax(log p + offset)``).
"""

from __future__ import annotations

import itertools

import numpy as np


def best_f1_cut(scores: np.ndarray, y: np.ndarray, n_cuts: int = 200) -> tuple[float, float]:
    """(cut, F1) of the decision ``scores > cut`` with the best F1 against binary ``y`` (N,), over
    ``n_cuts`` distinct quantiles of the scores; ties go to the lower cut (the more sensitive)."""
    scores, y = np.asarray(scores, float), np.asarray(y).astype(bool)
    cuts = np.unique(np.quantile(scores, np.linspace(0.0, 1.0, n_cuts)))
    pos, neg = np.sort(scores[y]), np.sort(scores[~y])
    tp = len(pos) - np.searchsorted(pos, cuts, side="right")
    fp = len(neg) - np.searchsorted(neg, cuts, side="right")
    fn = len(pos) - tp
    f1 = np.where(tp > 0, 2 * tp / np.maximum(2 * tp + fp + fn, 1), 0.0)
    i = int(np.argmax(f1))
    return float(cuts[i]), float(f1[i])


def best_balanced_cut(scores: np.ndarray, labels: np.ndarray) -> tuple[float, float]:
    """(cut, balanced accuracy) maximising the mean of the recalls of class 0 and class 1 for the
    rule ``scores >= cut``; candidates are midpoints between distinct scores (and one below / above
    all). One class only: +inf (never 1) when all are 0, -inf when all are 1, with NaN accuracy."""
    x, labels = np.asarray(scores, dtype=np.float64), np.asarray(labels, dtype=np.int64)
    if len(x) == 0 or len(np.unique(labels)) < 2:
        return float("inf") if (len(labels) == 0 or labels.max(initial=0) == 0) else float("-inf"), float("nan")
    order = np.argsort(x, kind="stable")
    x, y = x[order], labels[order]
    n1 = int(y.sum())
    n0 = len(y) - n1
    # cut before position i: predicted 1 = x[i:]; recall1 = ones at >= cut, recall0 = zeros below
    below_zero = np.concatenate([[0], np.cumsum(y == 0)])
    above_one = n1 - np.concatenate([[0], np.cumsum(y == 1)])
    valid = np.r_[True, x[1:] > x[:-1], True]                        # cut only between distinct values
    score = np.where(valid, 0.5 * (below_zero / n0 + above_one / n1), -1.0)
    i = int(np.argmax(score))
    if i == 0:
        cut = x[0] - 1e-9
    elif i == len(x):
        cut = x[-1] + 1e-9
    else:
        cut = 0.5 * (x[i - 1] + x[i])
    return float(cut), float(score[i])


def balanced_accuracy(y: np.ndarray, pred: np.ndarray, n_classes: int) -> float:
    """Mean recall over the classes present in ``y`` (sklearn's ``balanced_accuracy_score``)."""
    y, pred = np.asarray(y, int), np.asarray(pred, int)
    recalls = [float(np.mean(pred[y == c] == c)) for c in range(n_classes) if np.any(y == c)]
    return float(np.mean(recalls)) if recalls else float("nan")


def best_class_offsets(log_prob: np.ndarray, y: np.ndarray, grid: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """(offsets (C,), balanced accuracy) of ``argmax(log_prob + offsets)`` over a grid of offsets
    for classes 1 .. C-1 (class 0 stays at 0), best balanced accuracy on (N, C) ``log_prob`` against
    ``y`` (N,). Ties keep the offsets closest to zero (the plain argmax when nothing beats it)."""
    lp, y = np.asarray(log_prob, float), np.asarray(y, int)
    n_classes = lp.shape[1]
    grid = np.linspace(-3.0, 3.0, 25) if grid is None else np.asarray(grid, float)
    best = (np.zeros(n_classes), balanced_accuracy(y, lp.argmax(1), n_classes))
    for combo in sorted(itertools.product(grid, repeat=n_classes - 1), key=lambda c: float(np.abs(c).sum())):
        off = np.r_[0.0, combo]
        score = balanced_accuracy(y, (lp + off).argmax(1), n_classes)
        if score > best[1] + 1e-12:
            best = (off, score)
    return best
