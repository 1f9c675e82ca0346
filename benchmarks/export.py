"""Exported predictors (``make bench``): latency per step on one core of onnxruntime (1 intra-op
thread) and TorchScript, each as a ratio to eager PyTorch on the same graph (scikit-learn's
``SVC.predict`` for the SVM), for

1. the scleral streaming step (LSTM(100) + 2 FC(100) on a 20-step history, one 200 Hz sample in),
2. the perforation risk GRU (hidden 32, 20-step feature history, one sample's decision),
3. the palpation network (BiLSTM(16) on 1280-d video features + IMU + modulus; one 360-step
   recording per call, reported per step),
4. the perforation SVM (compiled decision map, ~1000 support vectors, one feature vector).

Fresh models of the paper's sizes (latency does not depend on the weights). Lower is better.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from models.palpation.module import PalpationModule
from models.perforation.risk_classifier import RiskClassifierModule
from models.perforation.risk_svm import RiskSVM
from models.scleral.warning_module import WarningModule
from pipelines.export import ExportSpec, export_spec, ort_session, quiet_jit
from pipelines.families.palpation.export import palpation_spec
from pipelines.families.perforation.export import gru_spec, svm_spec
from pipelines.families.scleral.export import streaming_spec

SCLERAL_TASK = {"sample_rate_hz": 200.0, "history": {"history": 20, "stride": 5}, "horizon": 100, "threshold_mN": 160.0,
                "fraction": 0.1, "train_step": 5, "eval_step": 5}


def per_call_s(fn: Callable[[], object], n: int) -> float:
    """Median seconds of ``fn()`` over ``n`` calls, in 5 blocks (after a warm-up)."""
    for _ in range(max(3, n // 10)):
        fn()
    blocks = []
    for _ in range(5):
        t0 = time.perf_counter()
        for _ in range(max(1, n // 5)):
            fn()
        blocks.append((time.perf_counter() - t0) / max(1, n // 5))
    return statistics.median(blocks)


def bench_spec(spec: ExportSpec, tmp: Path, n: int, eager: Callable[[], object] | None = None) -> dict[str, float]:
    """Seconds per call of eager (``eager`` or the spec's module), TorchScript and onnxruntime."""
    m = export_spec(spec, tmp / spec.name, tmp / "none.ckpt")
    with quiet_jit():
        ts = torch.jit.load(str(tmp / spec.name / m["files"]["torchscript"]))
    sess = ort_session(tmp / spec.name / m["files"]["onnx"], threads=1)
    args = tuple(spec.inputs.values())
    feeds = {k: v.numpy() for k, v in spec.inputs.items()}

    def run_eager():
        with torch.inference_mode():
            return spec.module(*args)

    def run_ts():
        with torch.inference_mode():
            return ts(*args)

    return {"eager": per_call_s(eager or run_eager, n), "torchscript": per_call_s(run_ts, n),
            "onnxruntime": per_call_s(lambda: sess.run(None, feeds), n)}


def _specs(quick: bool) -> list[tuple[str, ExportSpec, int, Callable[[], object] | None, int]]:
    """(label, spec, calls, eager override, steps per call)."""
    torch.manual_seed(0)
    scleral = WarningModule("lstm", {"hidden_size": 100, "fc_sizes": [100, 100]}, n_features=3, task=SCLERAL_TASK).eval()
    gru = RiskClassifierModule("risk_gru", {"hidden_size": 32, "fc_sizes": [32]}, n_features=6,
                               task={"history": 20, "history_stride": 5}).eval()
    palp = PalpationModule(video_dim=1280, imu_dim=18, use_modulus=True, temporal="bilstm", hidden=16, proj=32, n_out=3).eval()
    rng = np.random.default_rng(0)
    X = rng.normal(size=(4000 if not quick else 600, 6))
    z = X[:, 0] + 0.5 * X[:, 1] + 0.8 * rng.normal(size=len(X))
    svm = RiskSVM(C=10.0, columns=list(range(6))).fit(X, (z > 0.5).astype(int) + (z > 1.5))   # the paper's six features (the default)
    x1 = X[:1]
    n = 200 if quick else 2000
    return [
        ("scleral streaming step", streaming_spec(scleral), n, None, 1),
        ("perforation risk GRU", gru_spec(gru), n, None, 1),
        ("palpation network (360-step call)", palpation_spec(palp, steps=360), max(20, n // 20), None, 360),
        (f"perforation SVM ({svm.n_support} SV; eager = SVC.predict)", svm_spec(svm), n, lambda: svm.predict(x1), 1),
    ]


def rows(tmp: Path, quick: bool) -> list[tuple[str, float, str, str]]:
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        out = []
        for label, spec, n, eager, steps in _specs(quick):
            t = bench_spec(spec, tmp, n, eager)
            us = {k: 1e6 * v / steps for k, v in t.items()}
            detail = f"per step: eager {us['eager']:.1f} us, TorchScript {us['torchscript']:.1f} us, onnxruntime {us['onnxruntime']:.1f} us"
            out.append((f"{label}: onnxruntime / eager", t["onnxruntime"] / t["eager"], "< 1 (lower is better)", detail))
            out.append((f"{label}: TorchScript / eager", t["torchscript"] / t["eager"], "< 1 (lower is better)", detail))
        return out
    finally:
        torch.set_num_threads(threads)
