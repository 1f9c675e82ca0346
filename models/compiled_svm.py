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
import torch

from core.errors import ConfigError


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
            raise ConfigError(f"only the RBF kernel is compiled, got {svc.kernel!r}")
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


class RBFDecisionGraph(torch.nn.Module):
    """``CompiledRBFDecision`` as a torch module for export (TorchScript / ONNX), in float64 so it
    reproduces ``SVC.predict`` as the numpy path does.

    Input ``features`` (N, F_in) float64 raw features; ``columns`` picks the F the SVM was fitted on
    (None: all). Outputs ``label`` (N,) int64 and ``decision`` (N, n_pairs) float64 one-vs-one values
    (positive: the pair's first class). Votes: the class with most wins, ties to the lowest class."""

    def __init__(self, compiled: CompiledRBFDecision, columns: list[int] | None = None) -> None:
        super().__init__()
        c = compiled
        n_classes = len(c.classes)
        first = np.zeros((len(c.pairs), n_classes))
        second = np.zeros((len(c.pairs), n_classes))
        for p, (i, j) in enumerate(c.pairs):
            first[p, i], second[p, j] = 1.0, 1.0
        f64 = torch.float64
        self.register_buffer("columns", torch.as_tensor(list(range(len(c.mean))) if columns is None else list(columns), dtype=torch.long))
        for name, value in (("mean", c.mean), ("scale", c.scale), ("sv", c.sv), ("sv_sq", c.sv_sq), ("W", c.W), ("b", c.b),
                            ("first", first), ("second", second)):
            self.register_buffer(name, torch.as_tensor(np.asarray(value, dtype=float), dtype=f64))
        self.register_buffer("classes", torch.as_tensor(np.asarray(c.classes), dtype=torch.long))
        self.gamma = float(c.gamma)

    def forward(self, features: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        z = (features.index_select(1, self.columns) - self.mean) / self.scale
        d2 = torch.clamp(self.sv_sq[None, :] - 2.0 * (z @ self.sv.T) + (z * z).sum(1, keepdim=True), min=0.0)
        decision = torch.exp(-self.gamma * d2) @ self.W.T + self.b
        pos = (decision > 0).to(decision.dtype)
        votes = pos @ self.first + (1.0 - pos) @ self.second
        return self.classes[torch.argmax(votes, dim=1)], decision
