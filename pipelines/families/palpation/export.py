"""``evaluate.py dataset=palpation mode=export checkpoint.path=<.../best.ckpt>``: the visual-inertial
force network of a ``PalpationModule`` checkpoint on the inputs it uses (``models/palpation/export.py``).
The frozen backbone that makes the video features is not part of the graph (the manifest names it);
a checkpoint with a fine-tuned backbone is refused."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig

from core.errors import ConfigError
from models.checkpoint_io import load_lightning
from models.palpation.export import INPUT_ORDER, PalpationGraph
from models.palpation.module import PalpationModule
from pipelines.export import ExportSpec


def _used_inputs(hp: Any) -> dict[str, int]:
    """name -> feature width of the inputs the network takes (the modulus: 0, a (B,) input)."""
    dims = {"video": int(hp.video_dim), "imu": int(hp.imu_dim), "kinematics": int(hp.get("kin_dim") or 0)}
    used = {n: d for n, d in dims.items() if d}
    if hp.use_modulus:
        used["modulus"] = 0
    return used


def palpation_spec(module: PalpationModule, steps: int = 360, seed: int = 0, batch: int = 1) -> ExportSpec:
    """The network with example inputs of ``steps`` time steps (360: one 60-s recording at 6 Hz)."""
    if module.encoder is not None:
        raise ConfigError("this checkpoint fine-tunes its backbone (model.finetune): the exporter takes the network on cached "
                         "backbone features; export the backbone separately or train with a frozen one")
    hp = module.hparams
    used = _used_inputs(hp)
    stats = {n: (getattr(module, f"{n}_mean"), getattr(module, f"{n}_std")) for n in used}
    if getattr(module, "standardizes_target", False):
        stats["target"] = (module.target_mean, module.target_std)
    modulus_only = list(used) == ["modulus"]
    graph = PalpationGraph(module.net.eval(), list(used), stats, steps if modulus_only else None).eval()
    g = torch.Generator().manual_seed(seed)
    inputs: dict[str, torch.Tensor] = {}
    for n in (n for n in INPUT_ORDER if n in used):
        mean, std = (t.detach().float() for t in stats[n])
        shape = (batch,) if n == "modulus" else (batch, steps, used[n])
        inputs[n] = (mean.reshape(-1)[0] + std.reshape(-1)[0] * torch.randn(shape, generator=g)).float() if n == "modulus" else \
            (mean + std * torch.randn(shape, generator=g)).float()
    dyn = {n: {0: "batch"} if n == "modulus" else {0: "batch", 1: "time"} for n in inputs}
    dyn["force"] = {0: "batch"} if modulus_only else {0: "batch", 1: "time"}
    info = {k: v for k, v in dict(hp.get("info") or {}).items() if isinstance(v, (str, int, float, bool, list, type(None)))}
    return ExportSpec(
        name="palpation_force", module=graph, inputs=inputs, outputs=["force"], dynamic_axes=dyn,
        manifest={
            "units": {"video": "backbone features", "imu": "IMU channels as stored", "kinematics": "tool kinematics as stored",
                      "modulus": "kPa", "force": "N"},
            "temporal": str(hp.temporal), "n_out": int(hp.n_out), "info": info,
            "normalisation": {"inside_graph": True, **{n: {"mean": s[0].reshape(-1).tolist(), "std": s[1].reshape(-1).tolist()} for n, s in stats.items()}},
            "note": "one call per sequence (the temporal model may be bidirectional); video: the frozen backbone's features of each frame"
                    + ("; modulus alone: the graph's T is fixed" if modulus_only else ""),
        })


def export_specs(checkpoint: Path, cfg: DictConfig) -> list[ExportSpec]:
    """The force network of a palpation ``best.ckpt`` (loaded with ``weights_only=True``)."""
    steps = int(cfg.get("export", {}).get("steps") or 360)
    return [palpation_spec(load_lightning(PalpationModule, checkpoint), steps, int(cfg.get("seed", 0)))]
