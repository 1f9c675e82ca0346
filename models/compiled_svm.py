"""Fast evaluation of a fitted multi-class RBF ``sklearn.svm.SVC`` for one sample at a time.

``SVC.predict`` on a single sample spends most of its time in input validation and the libsvm call
set-up (about 0.5 ms here with a few thousand support vectors). The decision of libsvm's
one-vs-one scheme is a fixed linear map of the kernel vector:

    K_s = exp(-gamma * ||x - sv_s||^2)                  (n_SV,)
    dec_p = sum_s W[p, s] K_s + b_p                     one value per class pair p = (i, j), i < j
    vote i if dec_p > 0 else j; the class with most votes wins (ties: the lowest class)

``CompiledRBFDecision`` precomputes W (n_pairs, n_SV), the support vectors and their squared
norms, and the standardisation, so one prediction is a handful of numpy calls on small arrays. It
is exact: it reproduces ``SVC.predict`` (tested).
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import numpy as np


@dataclass
class CompiledRBFDecision:
    mean: np.ndarray        # (F,) standardisation applied before the kernel
    scale: np.ndarray       # (F,)
    sv: np.ndarray          # (n_SV, F) support vectors (standardised space)
    sv_sq: np.ndarray       # (n_SV,) squared norms
    W: np.ndarray           # (n_pairs, n_SV)
    b: np.ndarray           # (n_pairs,)
    gamma: float
    classes: np.ndarray     # (n_classes,) labels in libsvm order
    pairs: list[tuple[int, int]]

    @classmethod
    def from_svc(cls, svc, mean: np.ndarray | None = None, scale: np.ndarray | None = None) -> "CompiledRBFDecision":
        """From a fitted SVC (kernel 'rbf') and the standardisation its inputs went through."""
        if svc.kernel != "rbf":
            raise ValueError(f"only the RBF kernel is compiled, got {svc.kernel!r}")
        sv = np.asarray(svc.support_vectors_, dtype=float)
        n_classes = len(svc.classes_)
        starts = np.concatenate([[0], np.cumsum(svc.n_support_)])
        pairs = list(combinations(range(n_classes), 2))
        W = np.zeros((len(pairs), len(sv)))
        dual = np.asarray(svc.dual_coef_, dtype=float)
        for p, (i, j) in enumerate(pairs):
            si, sj = slice(starts[i], starts[i + 1]), slice(starts[j], starts[j + 1])
            # libsvm layout: row j-1 holds class i's coefficients against j, row i holds class j's against i
            W[p, si] = dual[j - 1, si]
            W[p, sj] = dual[i, sj]
        F = sv.shape[1]
        return cls(
            mean=np.zeros(F) if mean is None else np.asarray(mean, dtype=float),
            scale=np.ones(F) if scale is None else np.asarray(scale, dtype=float),
            sv=sv, sv_sq=(sv**2).sum(axis=1), W=W, b=np.asarray(svc.intercept_, dtype=float),
            gamma=float(svc._gamma), classes=np.asarray(svc.classes_), pairs=pairs,
        )

    def decision(self, X: np.ndarray) -> np.ndarray:
        """One-vs-one decision values (N, n_pairs) of raw (unstandardised) samples (N, F)."""
        Z = (np.atleast_2d(X) - self.mean) / self.scale
        d2 = np.maximum(self.sv_sq[None, :] - 2.0 * Z @ self.sv.T + (Z**2).sum(axis=1)[:, None], 0.0)
        return np.exp(-self.gamma * d2) @ self.W.T + self.b

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Class labels (N,) by one-vs-one voting."""
        dec = self.decision(X)
        votes = np.zeros((len(dec), len(self.classes)), dtype=np.int64)
        for p, (i, j) in enumerate(self.pairs):
            pos = dec[:, p] > 0
            votes[:, i] += pos
            votes[:, j] += ~pos
        return self.classes[np.argmax(votes, axis=1)]

    def predict_one(self, x: np.ndarray) -> int:
        """Label of one sample (F,): the online path, without batch bookkeeping."""
        z = (x - self.mean) / self.scale
        k = np.exp(-self.gamma * np.maximum(self.sv_sq - 2.0 * (self.sv @ z) + z @ z, 0.0))
        dec = self.W @ k + self.b
        votes = [0] * len(self.classes)
        for p, (i, j) in enumerate(self.pairs):
            if dec[p] > 0:
                votes[i] += 1
            else:
                votes[j] += 1
        return int(self.classes[votes.index(max(votes))])
