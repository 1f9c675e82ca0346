"""``evaluate.py dataset=perforation mode=export checkpoint.path=<...>``: the fold's risk classifier
as TorchScript and ONNX: the SVM (``best.skops``) through its compiled decision map, the neural
classifier (``best.ckpt``, e.g. experiment perforation_gru) on its feature histories. The front end
(Kalman filter + RLS) that makes the features stays in Python; its parameters are in the manifest."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig

from core.errors import ConfigError
from datasets.perforation.frontend import FEATURES
from models.checkpoint_io import load_lightning
from models.compiled_svm import RBFDecisionGraph
from models.perforation.export import RiskClassifierGraph
from models.perforation.risk_classifier import RiskClassifierModule
from models.perforation.risk_svm import RiskSVM
from pipelines.export import ExportSpec

LEVELS = {"0": "below alpha_1 f_p", "1": "between alpha_1 f_p and alpha_2 f_p", "2": "above alpha_2 f_p"}


def _feature_rows(rng: np.random.Generator, n: int, mean: np.ndarray, std: np.ndarray) -> np.ndarray:
    return mean + std * rng.standard_normal((n, len(mean)))


def svm_spec(svm: RiskSVM, seed: int = 0, batch: int = 1) -> ExportSpec:
    """The SVM's compiled decision map on (N, 7) raw front-end rows (float64; it reads ``columns_used``)."""
    if svm.compiled is None:
        raise ConfigError("the SVM is not fitted")
    graph = RBFDecisionGraph(svm.compiled, svm.columns).eval()
    x = np.zeros((batch, len(FEATURES)))
    cols = list(range(len(FEATURES))) if svm.columns is None else svm.columns
    x[:, cols] = _feature_rows(np.random.default_rng(seed), batch, svm.compiled.mean, svm.compiled.scale)
    return ExportSpec(
        name="risk_svm", module=graph, inputs={"features": torch.from_numpy(x)}, outputs=["level", "decision"],
        dynamic_axes={"features": {0: "batch"}, "level": {0: "batch"}, "decision": {0: "batch"}},
        manifest=_meta_entries(svm.meta) | {
            "feature_names": list(FEATURES), "columns_used": cols, "levels": LEVELS, "n_support": svm.n_support,
            "normalisation": {"inside_graph": True, "mean": svm.compiled.mean.tolist(), "scale": svm.compiled.scale.tolist()},
            "note": "one row per sample of the forward front end (datasets/perforation/frontend.py FrontEndStream); exact SVC.predict in float64",
        })


def gru_spec(module: RiskClassifierModule, seed: int = 0, batch: int = 1) -> ExportSpec:
    """The neural classifier on (B, L, F) raw histories of its own feature columns (float32; ``feature_names``)."""
    mean, std = module.feat_mean.detach().float(), module.feat_std.detach().float()
    graph = RiskClassifierGraph(module.net.eval(), mean, std).eval()
    task = dict(module.hparams.task or {})
    L = int(task.get("history", 1))
    g = torch.Generator().manual_seed(seed)
    x = (mean + std * torch.randn(batch, L, len(mean), generator=g)).float()
    return ExportSpec(
        name="risk_classifier", module=graph, inputs={"features": x}, outputs=["logits", "prob"],
        dynamic_axes={"features": {0: "batch"}, "logits": {0: "batch"}, "prob": {0: "batch"}},
        manifest=_meta_entries({"task": task, "front_end": module.hparams.front_end}) | {
            "feature_names": [FEATURES[c] for c in module.columns], "history": L, "history_stride": int(task.get("history_stride", 1)), "levels": LEVELS,
            "normalisation": {"inside_graph": True, "mean": mean.tolist(), "std": std.tolist()},
            "class_offsets": [float(v) for v in getattr(module, "class_offsets", torch.zeros(len(LEVELS))).tolist()],
            "note": "features: the last `history` front-end rows every `history_stride` samples, oldest first; "
                    "level = argmax(log(prob) + class_offsets) (offsets tuned on validation)",
        })


def _meta_entries(meta: dict[str, Any]) -> dict[str, Any]:
    return {k: meta[k] for k in ("task", "front_end") if meta.get(k) is not None}


def export_specs(checkpoint: Path, cfg: DictConfig) -> list[ExportSpec]:
    """The SVM of a ``.skops`` checkpoint or the neural classifier of a ``.ckpt`` (both loaded safely)."""
    seed = int(cfg.get("seed", 0))
    if checkpoint.suffix == ".skops":
        return [svm_spec(RiskSVM.load(checkpoint), seed)]
    if checkpoint.suffix == ".ckpt":
        return [gru_spec(load_lightning(RiskClassifierModule, checkpoint), seed)]
    raise ConfigError(f"checkpoint.path: '{checkpoint}': the perforation exporter takes an SVM (.skops) or a neural classifier (.ckpt); "
                     "the force-ratio rule (.json) is two thresholds, nothing to export")
