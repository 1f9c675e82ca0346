"""The online perforation-risk detector: one sample in (force N, depth mm), one risk level out.

Forward Kalman filter + RLS (``FrontEndStream``) -> features -> the classifier's single-sample path
(``CompiledRBFDecision.predict_one`` for the SVM, the thresholds on f_hat for the force-ratio rule).
Gives the same levels as the offline pipeline run with the forward filter on the same stream (tested).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from core.errors import ConfigError
from datasets.perforation.frontend import FEATURES, FrontEndParams, FrontEndStream
from models.perforation.force_ratio import ForceRatioRule
from models.perforation.risk_svm import RiskSVM


class RuleOnFeatures:
    """The force-ratio rule on a front-end row (``FEATURES``, 7 values): thresholds on its f_hat entry."""

    def __init__(self, rule: ForceRatioRule) -> None:
        self.rule = rule
        self.lo, self.hi = rule.thresholds_N
        self.column = FEATURES.index("f_hat")

    def predict_one(self, x: np.ndarray) -> int:
        f = float(x[self.column])
        return int(f >= self.lo) + int(f >= self.hi)


class OnlineRiskDetector:
    """``update(force, depth) -> level`` at the sensor rate; ``reset()`` for a new session."""

    def __init__(self, front_end: FrontEndParams, classifier: RiskSVM | RuleOnFeatures) -> None:
        if isinstance(classifier, RiskSVM) and classifier.compiled is None:
            raise ConfigError("the classifier is not fitted")
        self.front_end = FrontEndStream(front_end)
        self.classifier = classifier
        self._predict = classifier.predict_one
        self.level = 0

    @classmethod
    def from_checkpoint(cls, path: str | Path) -> "OnlineRiskDetector":
        """From a fold checkpoint of an SVM experiment (``best.skops``) or of the force-ratio rule
        (``best.json``); either carries its fold's front end."""
        if str(path).endswith(".json"):
            rule = ForceRatioRule.load(path)
            model, meta = RuleOnFeatures(rule), rule.meta
        else:
            model = RiskSVM.load(path)
            meta = model.meta
        if "front_end" not in meta:
            raise ConfigError(f"{path}: checkpoint has no front-end parameters (not written by the fold loop)")
        return cls(FrontEndParams.from_dict(meta["front_end"]), model)

    def reset(self) -> None:
        self.front_end.reset()
        self.level = 0

    def update(self, force_N: float, depth_mm: float) -> int:
        feats = self.front_end.update(force_N, depth_mm)
        self.level = self._predict(np.asarray(feats))
        return self.level
