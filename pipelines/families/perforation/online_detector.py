"""The online perforation-risk detector: one sample in (force N, depth mm), one risk level out.

Forward Kalman filter + RLS (``FrontEndStream``) -> features -> the classifier's single-sample path
(``CompiledRBFDecision.predict_one`` for the SVM). Gives the same levels as the offline pipeline
run with the forward filter on the same stream (tested).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from datasets.perforation.frontend import FrontEndParams, FrontEndStream
from models.perforation.risk_svm import RiskSVM


class OnlineRiskDetector:
    """``update(force, depth) -> level`` at the sensor rate; ``reset()`` for a new session."""

    def __init__(self, front_end: FrontEndParams, classifier: RiskSVM) -> None:
        if classifier.compiled is None:
            raise ValueError("the classifier is not fitted")
        self.front_end = FrontEndStream(front_end)
        self.classifier = classifier
        self._predict = classifier.compiled.predict_one
        self.level = 0

    @classmethod
    def from_checkpoint(cls, path: str | Path) -> "OnlineRiskDetector":
        """From a fold checkpoint of the SVM experiment (``best.joblib``), which carries its front end."""
        svm = RiskSVM.load(path)
        if "front_end" not in svm.meta:
            raise ValueError(f"{path}: checkpoint has no front-end parameters (not written by the fold loop)")
        return cls(FrontEndParams.from_dict(svm.meta["front_end"]), svm)

    def reset(self) -> None:
        self.front_end.reset()
        self.level = 0

    def update(self, force_N: float, depth_mm: float) -> int:
        feats = self.front_end.update(force_N, depth_mm)
        self.level = self._predict(np.asarray(feats))
        return self.level
