"""The force-ratio rule: the trivial baseline of the perforation-risk classifiers.

The risk labels are thresholds on the smoothed force at alpha_1 / alpha_2 times the demonstration's
force at perforation f_p (Sec. II-D). The rule applies the same thresholds to the estimated force
with f_p replaced by the mean f_p of the training demonstrations: it knows nothing about the film
in front of it, so it is exactly as good as f_p is predictable from the training films alone.

Its oracles (ceilings, not deployable: they read privileged simulator state of the test film)
scale the thresholds with the test demonstration's own f_p, or with the f_p its true stiffness
predicts (log-log least squares on the training films).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from core.errors import ConfigError

ORACLES = ("f_p", "stiffness")


class ForceRatioRule:
    """Level 0 below ``alpha_1 * f_p_ref``, 1 up to ``alpha_2 * f_p_ref``, 2 above; ``f_p_ref`` (N)
    is the mean of the training demonstrations' forces at perforation. ``meta`` carries what the
    fold loop records beside it (front end, task)."""

    def __init__(self, alpha_1: float = 0.2, alpha_2: float = 0.4, oracle: str | None = None) -> None:
        if not 0 < alpha_1 < alpha_2:
            raise ConfigError(f"need 0 < alpha_1 < alpha_2, got {alpha_1}, {alpha_2}")
        if oracle not in (None, *ORACLES):
            raise ConfigError(f"oracle {oracle!r}: valid are None (the deployable rule), {', '.join(ORACLES)}")
        self.alpha_1, self.alpha_2 = float(alpha_1), float(alpha_2)
        self.oracle = oracle
        self.f_p_ref: float | None = None
        self.log_fit: tuple[float, float] | None = None   # stiffness oracle: log f_p = a + b log stiffness_scale
        self.meta: dict[str, Any] = {}

    def fit_stiffness(self, stiffness_scale: np.ndarray | list[float], f_p: np.ndarray | list[float]) -> "ForceRatioRule":
        """The stiffness oracle's map: least squares of log f_p on log ``stiffness_scale`` over the
        training demonstrations (privileged simulator state; not deployable)."""
        s, f = np.asarray(stiffness_scale, float), np.asarray(f_p, float)
        if len(s) < 2 or not (np.all(s > 0) and np.all(f > 0)):
            raise ConfigError("the stiffness oracle needs two or more training demonstrations with positive stiffness and f_p")
        b, a = np.polyfit(np.log(s), np.log(f), 1)
        self.log_fit = (float(a), float(b))
        return self

    def reference_for(self, f_p: float | None = None, stiffness_scale: float | None = None) -> float:
        """The force at perforation (N) the thresholds scale with for one demonstration: the training
        mean (the deployable rule), its own ``f_p`` (the f_p oracle) or the one its true stiffness
        predicts (the stiffness oracle)."""
        if self.oracle is None:
            _ = self.thresholds_N   # raises when not fitted
            return float(self.f_p_ref)
        if self.oracle == "f_p":
            if f_p is None or not f_p > 0:
                raise ConfigError(f"the f_p oracle needs the demonstration's own force at perforation, got {f_p}")
            return float(f_p)
        if self.log_fit is None:
            raise RuntimeError("the stiffness oracle is not fitted (fit_stiffness)")
        if stiffness_scale is None or not stiffness_scale > 0:
            raise ConfigError(f"the stiffness oracle needs the demonstration's stiffness_scale, got {stiffness_scale}")
        a, b = self.log_fit
        return float(np.exp(a + b * np.log(stiffness_scale)))

    def predict_force_with(self, f_hat: np.ndarray, f_ref: float | np.ndarray) -> np.ndarray:
        """(N,) int levels of (N,) estimated forces against alpha_1 / alpha_2 x ``f_ref`` (N; one value or one per sample)."""
        f = np.asarray(f_hat, dtype=float)
        return (f >= self.alpha_1 * f_ref).astype(np.int64) + (f >= self.alpha_2 * f_ref).astype(np.int64)

    def fit(self, f_p: np.ndarray | list[float]) -> "ForceRatioRule":
        """``f_p``: (n_demonstrations,) forces at perforation (N) of the training demonstrations."""
        f = np.asarray(f_p, dtype=float)
        if f.size == 0 or not np.all(f > 0):
            raise ConfigError(f"need at least one positive force at perforation, got {f.tolist()}")
        self.f_p_ref = float(f.mean())
        return self

    @property
    def thresholds_N(self) -> tuple[float, float]:
        if self.f_p_ref is None:
            raise RuntimeError("ForceRatioRule is not fitted")
        return self.alpha_1 * self.f_p_ref, self.alpha_2 * self.f_p_ref

    def predict_force(self, f_hat: np.ndarray) -> np.ndarray:
        """(N,) int levels of the (N,) estimated forces (N)."""
        _ = self.thresholds_N   # raises when not fitted
        return self.predict_force_with(f_hat, self.f_p_ref)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        tmp.write_text(json.dumps({"alpha_1": self.alpha_1, "alpha_2": self.alpha_2, "f_p_ref": self.f_p_ref, "oracle": self.oracle,
                                   "log_fit": self.log_fit, "meta": self.meta}, indent=1))
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "ForceRatioRule":
        d = json.loads(Path(path).read_text())
        rule = cls(d["alpha_1"], d["alpha_2"], d.get("oracle"))
        rule.f_p_ref, rule.meta = d["f_p_ref"], d.get("meta", {})
        rule.log_fit = tuple(d["log_fit"]) if d.get("log_fit") else None
        return rule
