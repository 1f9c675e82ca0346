"""``evaluate.py mode=export checkpoint.path=...``: a checkpoint's online predictor(s) as TorchScript
(``torch.jit.trace``) and ONNX (``torch.onnx.export``, the TorchScript-based exporter: ``dynamo=False``),
each with a JSON manifest, written atomically into ``export.dir`` (default: ``<checkpoint folder>/export``).

A family exports by the module its manifest names (the adapter's ``exporter``, e.g.
``pipelines.families.<family>.export``), defining

    export_specs(checkpoint: Path, cfg: DictConfig) -> list[ExportSpec]

Each ``ExportSpec`` is an eager ``nn.Module`` in eval mode (normalisation inside the graph: it takes
raw inputs), named example inputs of real shapes, output names, dynamic axes and the manifest
entries the deployment needs (normalisation constants, how to carry state, the source checkpoint is
added here). After writing, every file is run once on the example inputs against the eager module
(TorchScript, and onnxruntime on one thread) and the largest absolute differences go into the manifest.
"""

from __future__ import annotations

import json
import logging
import os
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import import_module
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig
from torch import nn

from core.errors import ConfigError, MissingFileError, MissingModuleError

log = logging.getLogger(__name__)

MANIFEST_VERSION = 1


@dataclass
class ExportSpec:
    """One predictor to export. ``inputs``: name -> example tensor (its dtype is the graph's);
    ``dynamic_axes``: input/output name -> {axis: symbolic name} (e.g. a batch or time axis);
    ``manifest``: JSON-able entries for the deployment (normalisation, state, labels)."""

    name: str
    module: nn.Module
    inputs: dict[str, torch.Tensor]
    outputs: list[str]
    dynamic_axes: dict[str, dict[int, str]] = field(default_factory=dict)
    manifest: dict[str, Any] = field(default_factory=dict)


def family_exporter(dataset_cfg: Any) -> Any:
    """The export module that the manifest (adapter) of the dataset's family names, with a clear error
    naming the families that have one."""
    from pipelines.families.base import known_family_adapters, load_family

    family = load_family(dataset_cfg)
    if family.exporter is None:
        known = sorted(name for name, adapter in known_family_adapters().items() if adapter.exporter)
        raise MissingModuleError(f"family '{family.name}' has no exporter (its adapter names none); families with one: {', '.join(known)}")
    return import_module(family.exporter)


@contextmanager
def quiet_jit() -> Iterator[None]:
    """torch 2.14 marks ``torch.jit.trace`` / ``load`` deprecated (FutureWarning) while still the
    TorchScript engine; the warning says nothing a user of an export can act on. The tracer's
    warnings on the RNNs' shape checks and the ONNX exporter's on RNN batch sizes neither: every
    export is run against eager (``parity``) and the tests vary batch and time."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*torch\.jit.*deprecated", category=FutureWarning)
        warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)
        warnings.filterwarnings("ignore", message=r"Exporting a model to ONNX with a batch_size other than 1", category=UserWarning)
        yield


def _atomic(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


def write_json(path: Path, doc: dict[str, Any]) -> Path:
    """``doc`` as indented JSON at ``path``, atomically."""
    tmp = _atomic(path)
    tmp.write_text(json.dumps(doc, indent=2) + "\n")
    os.replace(tmp, path)
    return path


def _as_tuple(out: Any) -> tuple[torch.Tensor, ...]:
    return tuple(out) if isinstance(out, (tuple, list)) else (out,)


def save_torchscript(spec: ExportSpec, path: Path) -> Path:
    """``torch.jit.trace`` of the module on the example inputs, saved atomically."""
    with torch.no_grad(), quiet_jit():
        traced = torch.jit.trace(spec.module, tuple(spec.inputs.values()), check_trace=True)
    tmp = _atomic(path)
    traced.save(str(tmp))
    os.replace(tmp, path)
    return path


def save_onnx(spec: ExportSpec, path: Path, opset: int) -> Path:
    """``torch.onnx.export`` (dynamo=False) with named inputs / outputs and dynamic axes, checked
    with ``onnx.checker``, saved atomically."""
    import onnx

    tmp = _atomic(path)
    with torch.no_grad(), quiet_jit():
        torch.onnx.export(spec.module, tuple(spec.inputs.values()), str(tmp), input_names=list(spec.inputs), output_names=spec.outputs,
                          dynamic_axes=spec.dynamic_axes or None, opset_version=opset, dynamo=False)
    onnx.checker.check_model(onnx.load(str(tmp)))
    os.replace(tmp, path)
    return path


def ort_session(path: str | Path, threads: int = 1) -> Any:
    """An onnxruntime CPU session with ``threads`` intra-op (and one inter-op) threads."""
    import onnxruntime as ort

    so = ort.SessionOptions()
    so.intra_op_num_threads, so.inter_op_num_threads = int(threads), 1
    return ort.InferenceSession(str(path), so, providers=["CPUExecutionProvider"])


def parity(spec: ExportSpec, pt: Path, onnx_path: Path) -> dict[str, dict[str, float]]:
    """Largest absolute difference per output of TorchScript and onnxruntime against eager on the example inputs."""
    with torch.no_grad():
        ref = [o.numpy() for o in _as_tuple(spec.module(*spec.inputs.values()))]
        with quiet_jit():
            ts = [o.numpy() for o in _as_tuple(torch.jit.load(str(pt))(*spec.inputs.values()))]
    ox = ort_session(onnx_path).run(spec.outputs, {k: v.numpy() for k, v in spec.inputs.items()})
    return {"torchscript": {n: float(np.max(np.abs(r.astype(float) - t.astype(float)), initial=0.0)) for n, r, t in zip(spec.outputs, ref, ts, strict=True)},
            "onnxruntime": {n: float(np.max(np.abs(r.astype(float) - o.astype(float)), initial=0.0)) for n, r, o in zip(spec.outputs, ref, ox, strict=True)}}


def _tensor_entry(name: str, t: torch.Tensor, dyn: dict[int, str]) -> dict[str, Any]:
    return {"name": name, "dtype": str(t.dtype).removeprefix("torch."), "shape": [dyn.get(i, int(s)) for i, s in enumerate(t.shape)]}


def export_spec(spec: ExportSpec, out_dir: Path, checkpoint: Path, opset: int = 17, family: str | None = None) -> dict[str, Any]:
    """Write ``<name>.pt``, ``<name>.onnx`` and ``<name>.json`` (the manifest, last) into ``out_dir``; the manifest."""
    out_dir.mkdir(parents=True, exist_ok=True)
    spec.module.eval()
    pt = save_torchscript(spec, out_dir / f"{spec.name}.pt")
    ox = save_onnx(spec, out_dir / f"{spec.name}.onnx", opset)
    with torch.no_grad():
        outs = _as_tuple(spec.module(*spec.inputs.values()))
    manifest = {
        "manifest_version": MANIFEST_VERSION, "family": family, "predictor": spec.name, "source_checkpoint": str(checkpoint),
        "files": {"torchscript": pt.name, "onnx": ox.name}, "onnx_opset": opset, "onnx_exporter": "torch.onnx.export(dynamo=False)",
        "torch_version": torch.__version__,
        "inputs": [_tensor_entry(n, t, spec.dynamic_axes.get(n, {})) for n, t in spec.inputs.items()],
        "outputs": [_tensor_entry(n, t, spec.dynamic_axes.get(n, {})) for n, t in zip(spec.outputs, outs, strict=True)],
        **spec.manifest,
        "parity_on_example": parity(spec, pt, ox),
    }
    write_json(out_dir / f"{spec.name}.json", manifest)
    return manifest


def export_dir(cfg: DictConfig, checkpoint: Path) -> Path:
    """``export.dir`` or ``<checkpoint folder>/export``."""
    d = cfg.get("export", {}).get("dir")
    return Path(d) if d else checkpoint.parent / "export"


class CheckpointKindError(ConfigError):
    """A checkpoint that the family's exporter cannot read (another family's or model's)."""


def _checkpoint_kind(path: Path) -> str:
    """What a checkpoint file seems to hold, for the message: a Lightning checkpoint's hyper-parameter
    names, or the file type."""
    try:
        ck = torch.load(path, map_location="cpu", weights_only=True)
    except Exception:  # noqa: BLE001 - not a torch file (a scikit-learn or JSON model): its suffix says what it is
        return f"a '{path.suffix}' file"
    if isinstance(ck, dict) and isinstance(ck.get("hyper_parameters"), dict):
        names = sorted(ck["hyper_parameters"])
        return f"a Lightning checkpoint with hyper-parameters {', '.join(names[:8])}{', ...' if len(names) > 8 else ''}"
    return "a torch file without Lightning hyper-parameters"


def run_export(cfg: DictConfig) -> list[dict[str, Any]]:
    """The ``mode=export`` report: every predictor of ``checkpoint.path`` exported; their manifests."""
    checkpoint = Path(str(cfg.checkpoint.path))
    if not checkpoint.exists():
        raise MissingFileError(f"checkpoint.path: '{checkpoint}' does not exist")
    family = str(cfg.dataset.family)
    try:
        specs = family_exporter(cfg.dataset).export_specs(checkpoint, cfg)
    except (RuntimeError, TypeError, KeyError, AttributeError) as exc:
        # a checkpoint of another family or model (its state dict or hyper-parameters do not fit): say which file and what it holds
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise CheckpointKindError(f"checkpoint.path '{checkpoint}' is not a checkpoint the {family} exporter reads "
                                  f"({_checkpoint_kind(checkpoint)}; {type(exc).__name__}: {first}); give dataset=<its family> "
                                  f"or the best checkpoint of a {family} experiment (checkpoints/{family}/<experiment>/<fold>/...)") from exc
    out_dir = export_dir(cfg, checkpoint)
    opset = int(cfg.get("export", {}).get("opset", 17))
    manifests = [export_spec(s, out_dir, checkpoint, opset, family) for s in specs]
    for m in manifests:
        log.info("exported %s: %s, %s (+ %s.json) in %s; largest difference to eager: %s", m["predictor"], m["files"]["torchscript"],
                 m["files"]["onnx"], m["predictor"], out_dir, m["parity_on_example"])
    return manifests
