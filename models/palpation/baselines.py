"""Trivial baselines of the palpation force estimate, run as ``FoldEstimator``s by the same fold loop
and metric code as the network: the training-mean force, ridge regression on the IMU channels (with
the tissue's Young's modulus and its products with the IMU), the same on the tool kinematics of a
robot's log, ridge regression on down-sampled grey frames. Each ridge's alpha is chosen on the fold's validation recordings (never on test).

They read a set-up datamodule through a small duck-typed interface (no import of the dataset
package): ``dm.ids[split]`` recording ids, ``dm.items[rid]`` a dict with ``imu`` (T, 18) or None,
``kinematics`` (T, K) or None,
``grey`` (T, g*g) or None, ``modulus`` (kPa), ``y`` (T, n_out) N and ``rec`` (index of the recording
among the datamodule's ids)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from core.errors import ConfigError, UnknownNameError
from models.checkpoint_io import load_npz_json, save_npz_json

BASELINES = ("mean", "ridge_imu", "ridge_kinematics", "ridge_grey")


def lagged(x: np.ndarray, window: int) -> np.ndarray:
    """(T, D) -> (T, D * (2 * window + 1)): each step with its ``window`` neighbours on either side
    (edge values repeated), the temporal context a BiLSTM has, linearly."""
    if window <= 0:
        return x
    pad = np.pad(x, ((window, window), (0, 0)), mode="edge")
    return np.concatenate([pad[k : k + len(x)] for k in range(2 * window + 1)], axis=1)


def ridge_fit(X: np.ndarray, Y: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """Ridge regression with an unpenalised intercept: (W (D, n_out), b (n_out,)) minimising
    |Y - X W - b|^2 + alpha |W|^2 (solved in closed form on the centred data)."""
    xm, ym = X.mean(0), Y.mean(0)
    Xc, Yc = X - xm, Y - ym
    W = np.linalg.solve(Xc.T @ Xc + alpha * np.eye(X.shape[1]), Xc.T @ Yc)
    return W, ym - xm @ W


@dataclass
class PalpationBaseline:
    """One trivial baseline (``kind``: mean | ridge_imu | ridge_kinematics | ridge_grey) as a ``FoldEstimator``.

    ``alphas``: the ridge penalties tried (on standardised features); the one with the lowest mean
    squared error on the validation recordings is kept (the first, when the fold has none).
    ``window``: neighbouring steps on either side joined to each step's features."""

    kind: str = "mean"
    alphas: tuple[float, ...] = (1e-2, 1e-1, 1.0, 10.0, 100.0, 1e3, 1e4)
    window: int = 1
    state: dict[str, Any] = field(default_factory=dict)

    checkpoint_name = "baseline.npz"   # arrays + JSON (models.checkpoint_io): never a pickle
    trainable = False

    def __post_init__(self) -> None:
        if self.kind not in BASELINES:
            raise UnknownNameError(f"unknown palpation baseline '{self.kind}'; valid: {', '.join(BASELINES)}")
        self.alphas = tuple(float(a) for a in self.alphas)

    # -- features ---------------------------------------------------------------------------------
    def _raw(self, item: dict) -> np.ndarray:
        if self.kind in ("ridge_imu", "ridge_kinematics"):
            key = "imu" if self.kind == "ridge_imu" else "kinematics"
            if item.get(key) is None:
                raise ConfigError(f"{self.kind} needs the {key} input (model.inputs.{key}=true)")
            x = np.asarray(item[key], dtype=float)
            modulus = float(item["modulus"])  # not measured (NaN): a constant 0, which the ridge ignores
            return np.concatenate([x, np.full((len(x), 1), modulus if np.isfinite(modulus) else 0.0)], axis=1)
        if item.get("grey") is None:
            raise ConfigError("ridge_grey needs the down-sampled grey frames (model.inputs.grey > 0)")
        return np.asarray(item["grey"], dtype=float)

    def _features(self, item: dict) -> np.ndarray:
        """Standardised (training statistics) step features with their lags; for ridge_imu also each
        IMU channel times the standardised modulus (force = stiffness x indentation)."""
        z = (self._raw(item) - self.state["mu"]) / self.state["sd"]
        if self.kind in ("ridge_imu", "ridge_kinematics"):
            z = np.concatenate([z, z[:, :-1] * z[:, -1:]], axis=1)
        return lagged(z, int(self.window))

    def _stack(self, dm: Any, split: str) -> tuple[np.ndarray, np.ndarray]:
        items = [dm.items[r] for r in dm.ids[split]]
        return (np.concatenate([self._features(it) for it in items]), np.concatenate([np.asarray(it["y"], dtype=float) for it in items]))

    # -- FoldEstimator ----------------------------------------------------------------------------
    def fit_fold(self, dm: Any) -> None:
        """Fit on the training recordings; choose alpha on the validation recordings."""
        train = [dm.items[r] for r in dm.ids["train"]]
        Y = np.concatenate([np.asarray(it["y"], dtype=float) for it in train])
        self.state = {"mean": Y.mean(0)}
        if self.kind == "mean":
            return
        raw = np.concatenate([self._raw(it) for it in train])
        self.state.update(mu=raw.mean(0), sd=np.maximum(raw.std(0), 1e-6))
        X = np.concatenate([self._features(it) for it in train])
        val_mse = {}
        if dm.ids.get("val"):
            Xv, Yv = self._stack(dm, "val")
            for a in self.alphas:
                W, b = ridge_fit(X, Y, a)
                val_mse[a] = float(np.mean((Xv @ W + b - Yv) ** 2))
        alpha = min(val_mse, key=val_mse.get) if val_mse else self.alphas[0]
        W, b = ridge_fit(X, Y, alpha)
        self.state.update(alpha=alpha, W=W, b=b, val_mse=val_mse)

    def predict(self, item: dict) -> np.ndarray:
        """(T, n_out) forces (N) of one recording."""
        T = len(item["y"])
        if self.kind == "mean":
            return np.tile(self.state["mean"], (T, 1))
        return self._features(item) @ self.state["W"] + self.state["b"]

    def predict_fold(self, dm: Any) -> list[dict[str, torch.Tensor]]:
        """One prediction dict per test recording: pred / y (1, T, n_out), mask (1, T), rec (1,)."""
        out = []
        for rid in dm.ids["test"]:
            it = dm.items[rid]
            y = np.asarray(it["y"], dtype=np.float32)
            out.append({"pred": torch.from_numpy(self.predict(it).astype(np.float32))[None], "y": torch.from_numpy(y)[None],
                        "mask": torch.ones(1, len(y), dtype=torch.bool), "rec": torch.tensor([int(it["rec"])])})
        return out

    def save(self, path: str | Path) -> Path:
        """Arrays + JSON in one ``.npz``, written atomically (``models.checkpoint_io``)."""
        return save_npz_json(path, {"kind": self.kind, "alphas": list(self.alphas), "window": int(self.window), "state": self.state})

    @classmethod
    def load(cls, path: str | Path) -> "PalpationBaseline":
        """A saved baseline; a pickle (the old ``baseline.pkl``) is refused (``CheckpointRefusedError``)."""
        d = load_npz_json(path)
        return cls(str(d["kind"]), tuple(d["alphas"]), int(d["window"]), dict(d["state"]))
