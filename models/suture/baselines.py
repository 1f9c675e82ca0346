"""Trivial baselines of the suture force, run as ``FoldEstimator``s by the same fold loop and metric
code as the networks: the training-mean force, and ridge regression on the tool position (with its
recent history: the positions of ``lags`` earlier frames and the travel since the sequence's first
frame), alpha chosen on the fold's validation sequences (never on test).

They read a set-up datamodule through a duck-typed interface (no import of the dataset package):
``dm.ids[split]`` and ``dm.arrays(split)`` -> pos (N, 3) normalised, y (N,) N, rec (N,), step (N,)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from core.errors import UnknownNameError
from models.checkpoint_io import load_npz_json, save_npz_json

KINDS = ("mean", "ridge_position")


def position_features(pos: np.ndarray, rec: np.ndarray, step: np.ndarray, lags: tuple[int, ...]) -> np.ndarray:
    """(N, 3 * (1 + len(lags)) + 4): the position, its value ``lag`` frames earlier (the sequence's
    first frame before its start), the displacement from the sequence's first frame and its norm."""
    start = np.flatnonzero(step == 0)
    first = pos[start[np.searchsorted(start, np.arange(len(pos)), side="right") - 1]]
    cols = [pos]
    for lag in lags:
        idx = np.arange(len(pos)) - np.minimum(step, lag)
        cols.append(pos[idx])
    disp = pos - first
    cols += [disp, np.linalg.norm(disp, axis=1, keepdims=True)]
    return np.concatenate(cols, 1)


def ridge_fit(X: np.ndarray, y: np.ndarray, alpha: float) -> tuple[np.ndarray, float]:
    """Ridge with an unpenalised intercept, closed form on centred data: (w (D,), b)."""
    xm, ym = X.mean(0), y.mean()
    Xc = X - xm
    w = np.linalg.solve(Xc.T @ Xc + alpha * np.eye(X.shape[1]), Xc.T @ (y - ym))
    return w, float(ym - xm @ w)


@dataclass
class SutureBaseline:
    """``kind``: mean | ridge_position. ``alphas``: ridge penalties (on standardised features), the
    one with the lowest validation MSE kept (the first when the fold has no validation sequences)."""

    kind: str = "mean"
    alphas: tuple[float, ...] = (1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3)
    lags: tuple[int, ...] = (1, 3)
    state: dict[str, Any] = field(default_factory=dict)

    checkpoint_name = "baseline.npz"   # arrays + JSON (models.checkpoint_io): never a pickle
    trainable = False

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise UnknownNameError(f"unknown suture baseline '{self.kind}'; valid: {', '.join(KINDS)}")

    def _X(self, a: dict[str, np.ndarray]) -> np.ndarray:
        return position_features(a["pos"], a["rec"], a["step"], tuple(self.lags))

    def fit_fold(self, dm: Any) -> None:
        tr = dm.arrays("train")
        if self.kind == "mean":
            self.state = {"mean": float(np.mean(tr["y"]))}
            return
        X = self._X(tr)
        mu, sd = X.mean(0), np.maximum(X.std(0), 1e-9)
        Z = (X - mu) / sd
        fits = {a: ridge_fit(Z, tr["y"], a) for a in self.alphas}
        val_mse = {}
        if dm.ids.get("val"):
            va = dm.arrays("val")
            Zv = (self._X(va) - mu) / sd
            val_mse = {a: float(np.mean((Zv @ w + b - va["y"]) ** 2)) for a, (w, b) in fits.items()}
        alpha = min(val_mse, key=val_mse.get) if val_mse else self.alphas[0]
        w, b = fits[alpha]
        self.state = {"mu": mu, "sd": sd, "w": w, "b": b, "alpha": alpha, "val_mse": val_mse}

    def predict_arrays(self, a: dict[str, np.ndarray]) -> np.ndarray:
        if self.kind == "mean":
            return np.full(len(a["y"]), self.state["mean"], dtype=np.float32)
        Z = (self._X(a) - self.state["mu"]) / self.state["sd"]
        return (Z @ self.state["w"] + self.state["b"]).astype(np.float32)

    def predict_fold(self, dm: Any) -> list[dict[str, np.ndarray]]:
        a = dm.arrays("test")
        return [{"pred": self.predict_arrays(a), "y": a["y"], "rec": a["rec"], "step": a["step"]}]

    def save(self, path: str | Path) -> Path:
        """Arrays + JSON in one ``.npz``, written atomically (``models.checkpoint_io``)."""
        return save_npz_json(path, {"kind": self.kind, "alphas": list(self.alphas), "lags": list(self.lags), "state": self.state})

    @classmethod
    def load(cls, path: str | Path) -> "SutureBaseline":
        """A saved baseline; a pickle (the old ``baseline.pkl``) is refused (``CheckpointRefusedError``)."""
        d = load_npz_json(path)
        return cls(str(d["kind"]), tuple(d["alphas"]), tuple(int(v) for v in d["lags"]), dict(d["state"]))
