"""``evaluate.py dataset=scleral mode=export checkpoint.path=<.../best.ckpt>``: the streaming
early-warning predictor of a ``WarningModule`` checkpoint as one per-sample step graph with its state
(``models/scleral/export.py``)."""

from __future__ import annotations

from pathlib import Path

import torch
from omegaconf import DictConfig

from datasets.scleral.datamodule import WarningTaskSpec, refuse_oracle
from models.checkpoint_io import load_lightning
from models.scleral.export import StreamingStep
from models.scleral.warning_module import WarningModule
from pipelines.export import ExportSpec


def streaming_spec(module: WarningModule, seed: int = 0) -> ExportSpec:
    """The step graph of ``module`` with an example state of real shape (a window of forces drawn
    around the training statistics)."""
    spec = WarningTaskSpec.from_dict(module.hparams.task)
    refuse_oracle(spec, "the checkpoint", "be exported")
    raw = bool(getattr(module.net, "uses_raw_input", False))   # e.g. the threshold baselines: no standardisation
    mean, std = module.feat_mean.detach().float(), module.feat_std.detach().float()
    step = StreamingStep(module.net.eval(), mean * 0 if raw else mean, std * 0 + 1 if raw else std, spec.history.history, spec.history.stride).eval()
    g = torch.Generator().manual_seed(seed)
    window = (mean + std * torch.randn(1, step.span, 3, generator=g)).float()
    force = (mean[:2] + std[:2] * torch.randn(1, 2, generator=g)).float()
    return ExportSpec(
        name="streaming_step", module=step, inputs={"window": window, "force_xy": force}, outputs=["window_next", "prob"],
        manifest={
            "units": {"force_xy": "mN", "window": "mN ([Fx, Fy, |F|] per sample, oldest first)", "prob": "probability"},
            "sample_rate_hz": float(spec.sample_rate_hz), "history": int(spec.history.history), "stride": int(spec.history.stride),
            "span": int(step.span), "emit_every": int(spec.eval_step),
            "threshold": float(getattr(module, "decision_cut", 0.5)),   # warning: prob > threshold (tuned on validation)
            "state": {"window_next": "window", "initial": "zeros (1, span, 3)"},
            "schedule": "call once per sample k = 0, 1, ...; use prob when k >= span - 1 and (k - (span - 1)) % emit_every == 0, hold it in between",
            "normalisation": {"inside_graph": True, "mean": step.mean.tolist(), "std": step.std.tolist()},
            "horizon_samples": int(spec.horizon), "threshold_mN": float(spec.threshold_mN),
        })


def export_specs(checkpoint: Path, cfg: DictConfig) -> list[ExportSpec]:
    """The streaming step of a scleral ``best.ckpt`` (loaded with ``weights_only=True``)."""
    return [streaming_spec(load_lightning(WarningModule, checkpoint), int(cfg.get("seed", 0)))]
