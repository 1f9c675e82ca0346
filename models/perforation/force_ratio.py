"""The force-ratio rule: the trivial baseline of the perforation-risk classifiers.

The risk labels are thresholds on the smoothed force at alpha_1 / alpha_2 times the demonstration's
force at perforation f_p (Sec. II-D). The rule applies the same thresholds to the estimated force
with f_p replaced by the mean f_p of the training demonstrations: it knows nothing about the film
in front of it, so it is exactly as good as f_p is predictable from the training films alone.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np


class ForceRatioRule:
    """Level 0 below ``alpha_1 * f_p_ref``, 1 up to ``alpha_2 * f_p_ref``, 2 above; ``f_p_ref`` (N)
    is the mean of the training demonstrations' forces at perforation. ``meta`` carries what the
    fold loop records beside it (front end, task)."""

    def __init__(self, alpha_1: float = 0.2, alpha_2: float = 0.4) -> None:
        if not 0 < alpha_1 < alpha_2:
            raise ValueError(f"need 0 < alpha_1 < alpha_2, got {alpha_1}, {alpha_2}")
        self.alpha_1, self.alpha_2 = float(alpha_1), float(alpha_2)
        self.f_p_ref: float | None = None
        self.meta: dict[str, Any] = {}

    def fit(self, f_p: np.ndarray | list[float]) -> "ForceRatioRule":
        """``f_p``: (n_demonstrations,) forces at perforation (N) of the training demonstrations."""
        f = np.asarray(f_p, dtype=float)
        if f.size == 0 or not np.all(f > 0):
            raise ValueError(f"need at least one positive force at perforation, got {f.tolist()}")
        self.f_p_ref = float(f.mean())
        return self

    @property
    def thresholds_N(self) -> tuple[float, float]:
        if self.f_p_ref is None:
            raise RuntimeError("ForceRatioRule is not fitted")
        return self.alpha_1 * self.f_p_ref, self.alpha_2 * self.f_p_ref

    def predict_force(self, f_hat: np.ndarray) -> np.ndarray:
        """(N,) int levels of the (N,) estimated forces (N)."""
        lo, hi = self.thresholds_N
        f = np.asarray(f_hat, dtype=float)
        return (f >= lo).astype(np.int64) + (f >= hi).astype(np.int64)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        tmp.write_text(json.dumps({"alpha_1": self.alpha_1, "alpha_2": self.alpha_2, "f_p_ref": self.f_p_ref, "meta": self.meta}, indent=1))
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "ForceRatioRule":
        d = json.loads(Path(path).read_text())
        rule = cls(d["alpha_1"], d["alpha_2"])
        rule.f_p_ref, rule.meta = d["f_p_ref"], d.get("meta", {})
        return rule
