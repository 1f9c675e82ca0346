"""The perforation paper's classifier: C-SVM, RBF kernel, class weights [1, 1.2, 2], on features
standardised with the training fold's statistics (Sec. II-D, Eq. 5-7).

Saved with ``skops.io`` (``best.skops``): the fitted SVC and scaler plus a JSON document of the
settings and ``meta``; loading trusts only skops' default types (numpy, scikit-learn), so a file that
names any other type, or a pickle, is refused (``models.checkpoint_io.CheckpointRefusedError``)."""

from __future__ import annotations

import json
import logging
import os
import time
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
from sklearn.preprocessing import StandardScaler
from sklearn.svm import SVC

from core.errors import MissingFileError
from models.checkpoint_io import CheckpointRefusedError, canonical_skops
from models.compiled_svm import CompiledRBFDecision

log = logging.getLogger(__name__)


class RiskSVM:
    """Standardiser + ``sklearn.svm.SVC`` on (N, F) front-end features (or the ``columns`` of them), with the
    compiled single-sample path.
    ``meta`` carries what the online detector needs besides the SVM (front-end parameters, task)."""

    def __init__(self, C: float = 10.0, gamma: float | str = "scale", class_weight: list[float] | None = None,
                 cache_size_mb: float = 500, max_iter: int = -1, columns: list[int] | None = None) -> None:
        self.C, self.gamma = float(C), gamma
        self.columns = None if columns is None else [int(c) for c in columns]  # feature columns used (None: all)
        self.class_weight = list(class_weight or [1.0, 1.2, 2.0])
        self.cache_size_mb, self.max_iter = float(cache_size_mb), int(max_iter)
        self.scaler: StandardScaler | None = None
        self.svc: SVC | None = None
        self.compiled: CompiledRBFDecision | None = None
        self.meta: dict[str, Any] = {}
        self.fit_seconds = 0.0

    def _select(self, X: np.ndarray) -> np.ndarray:
        """(N, F) -> (N, len(columns)) (all columns when ``columns`` is None); (F,) -> (len(columns),)."""
        cols = getattr(self, "columns", None)  # models saved before ``columns`` existed use all features
        return X if cols is None else np.asarray(X)[..., cols]

    def fit(self, X: np.ndarray, y: np.ndarray) -> "RiskSVM":
        X = self._select(X)
        self.scaler = StandardScaler().fit(X)
        weights = {c: self.class_weight[int(c)] for c in np.unique(y)}
        self.svc = SVC(C=self.C, kernel="rbf", gamma=self.gamma, class_weight=weights, cache_size=self.cache_size_mb, max_iter=self.max_iter)
        t0 = time.perf_counter()
        self.svc.fit(self.scaler.transform(X), y)
        self.fit_seconds = time.perf_counter() - t0
        self.compiled = CompiledRBFDecision.from_svc(self.svc, self.scaler.mean_, self.scaler.scale_)
        log.info("SVC fit on %d samples in %.1f s: %d support vectors", len(y), self.fit_seconds, len(self.svc.support_vectors_))
        return self

    def predict(self, X: np.ndarray) -> np.ndarray:
        """scikit-learn's prediction (the reference the compiled path is tested against)."""
        if self.svc is None:
            raise RuntimeError("RiskSVM is not fitted")
        return self.svc.predict(self.scaler.transform(self._select(X)))

    def predict_one(self, x: np.ndarray) -> int:
        """Level of one (F,) feature vector (the compiled decision, no scikit-learn call)."""
        return self.compiled.predict_one(self._select(x))

    @property
    def n_support(self) -> int:
        return 0 if self.svc is None else int(len(self.svc.support_vectors_))

    def settings(self) -> dict[str, Any]:
        """The constructor arguments and ``meta``: JSON-able (not the fit time: a saved model is the same
        bytes on every run)."""
        return {"C": self.C, "gamma": self.gamma, "class_weight": self.class_weight, "cache_size_mb": self.cache_size_mb,
                "max_iter": self.max_iter, "columns": self.columns, "meta": self.meta}

    def save(self, path: str | Path) -> Path:
        """A skops file (atomically: a temporary file, then a rename) of the scaler, the SVC and the settings."""
        import skops.io as sio

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
        sio.dump({"format": "surgforce.risk_svm/1", "settings": json.dumps(self.settings()), "scaler": self.scaler, "svc": self.svc}, tmp)
        canonical_skops(tmp)   # skops names entries by memory address and stamps the time: the same model, the same bytes
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> "RiskSVM":
        """A saved model. Only skops' default trusted types are accepted; anything else (a pickle such
        as the old ``best.joblib``, a skops file naming other types) raises ``CheckpointRefusedError``."""
        import skops.io as sio
        from skops.io.exceptions import UntrustedTypesFoundException

        path = Path(path)
        if not path.exists():
            raise MissingFileError(f"checkpoint '{path}' does not exist")
        try:
            d = sio.load(path)  # trusted=None: skops' default trusted types only
        except UntrustedTypesFoundException as exc:
            raise CheckpointRefusedError(path, f"names types that are not trusted: {exc}") from None
        except (zipfile.BadZipFile, KeyError, ValueError, OSError) as exc:
            raise CheckpointRefusedError(path, f"not a skops file of a RiskSVM ({type(exc).__name__}: {exc}); "
                                               "pickles (e.g. an old best.joblib) are never loaded: retrain or re-save") from None
        if not isinstance(d, dict) or d.get("format") != "surgforce.risk_svm/1":
            raise CheckpointRefusedError(path, "not a RiskSVM checkpoint (no 'format': 'surgforce.risk_svm/1')")
        if not isinstance(d["svc"], SVC) or not isinstance(d["scaler"], (StandardScaler, type(None))):
            raise CheckpointRefusedError(path, f"holds a {type(d['svc']).__name__} / {type(d['scaler']).__name__}, not an SVC / StandardScaler")
        st = json.loads(d["settings"])
        obj = cls(st["C"], st["gamma"], st["class_weight"], st["cache_size_mb"], st["max_iter"], st["columns"])
        obj.meta, obj.fit_seconds = st["meta"], float(st.get("fit_seconds", 0.0))   # not saved since byte-stable checkpoints
        obj.scaler, obj.svc = d["scaler"], d["svc"]
        if obj.columns is None and obj.scaler is not None:   # saved before the front end grew columns: its first ones
            obj.columns = list(range(int(obj.scaler.n_features_in_)))
        if obj.svc is not None:
            obj.compiled = CompiledRBFDecision.from_svc(obj.svc, obj.scaler.mean_, obj.scaler.scale_)
        return obj
