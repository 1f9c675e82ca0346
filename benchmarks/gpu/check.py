"""`make gpu-check`: what an NVIDIA GPU gives the vision families and the streaming predictor.

    python -m benchmarks.gpu.check [--compile] [--fold] [--device cpu --quick]

1. Vision throughput (frames/s, forward + backward of a training step) of the palpation backbone
   (DenseNet-201 at 224 px), the suture encoder (light Inception-ResNet-v2 at 320 x 240) and the
   endovascular action CNN (64 x 64), each in fp32, bf16 mixed precision (autocast) and bf16 with
   channels-last memory; ``--compile`` adds ``torch.compile`` of the bf16 channels-last model.
   Ratios are against fp32 on the same device, measured in this process.
2. The streaming warning network (scleral LSTM, one 500 ms window per step): latency per step on
   the GPU against the CPU, and a batch of 4096 windows (what a replay of many recordings costs).
3. ``--fold``: one fold of the palpation Table II at the paper's size (one variant, DenseNet-201 +
   BiLSTM, operator O4 held out, bf16-mixed, 20 epochs; ``--weights``) through ``train.py``,
   with its wall time and test RMSE / R².

Without a CUDA device it says so and exits 0 (``--device cpu --quick`` runs parts 1-2 on the CPU at
tiny sizes, which the tests use to keep this script working).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import torch
from torch import nn

ROOT = Path(__file__).resolve().parents[2]


def vision_models(quick: bool) -> list[tuple[str, Callable[[], nn.Module], tuple[int, ...]]]:
    """(name, builder, input shape (C, H, W)) of the vision models a GPU should speed up."""
    from models.backbones import build_backbone
    from models.endovascular.networks import ActionNet
    from models.suture.inception_resnet import LightInceptionResNetV2

    def densenet() -> nn.Module:
        backbone, spec = build_backbone("densenet201", "none")
        return nn.Sequential(backbone, nn.Linear(spec.feature_dim, 1))

    size = 32 if quick else 224            # quick: only that it runs (the tests), the smallest input the networks take
    suture_hw = (80, 96) if quick else (240, 320)   # the smallest the light Inception-ResNet (valid padding) takes
    return [
        ("palpation densenet201", densenet, (3, size, size)),
        ("suture inception-resnet", lambda: LightInceptionResNetV2(width=0.25 if quick else 1.0), (3, *suture_hw)),
        ("endovascular action CNN", lambda: ActionNet((64, 64)), (1, 64, 64)),
    ]


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def train_step_rate(model: nn.Module, shape: tuple[int, ...], batch: int, device: torch.device, bf16: bool, channels_last: bool,
                    steps: int, warmup: int = 2) -> float:
    """Frames per second of ``steps`` training steps (forward, L2 loss, backward, Adam) after ``warmup`` steps."""
    model = model.to(device).train()
    x = torch.randn(batch, *shape, device=device)
    if channels_last:
        model = model.to(memory_format=torch.channels_last)
        x = x.contiguous(memory_format=torch.channels_last)
    opt = torch.optim.Adam(model.parameters(), 1e-4)
    target = torch.zeros(batch, device=device)

    def step() -> None:
        opt.zero_grad(set_to_none=True)
        with torch.autocast(device.type, torch.bfloat16, enabled=bf16):
            out = model(x).reshape(batch, -1)[:, 0]
        nn.functional.mse_loss(out.float(), target).backward()
        opt.step()

    for _ in range(warmup):
        step()
    sync(device)
    t0 = time.perf_counter()
    for _ in range(steps):
        step()
    sync(device)
    return batch * steps / (time.perf_counter() - t0)


def vision_rows(device: torch.device, quick: bool, compile_: bool) -> list[str]:
    batch, steps, warmup = (2, 1, 1) if quick else (32, 10, 2)   # quick: only that each variant runs (the tests)
    lines = []
    for name, build, shape in vision_models(quick):
        base = train_step_rate(build(), shape, batch, device, False, False, steps, warmup)
        variants = {"bf16": (True, False), "bf16+channels_last": (True, True)}
        rates = {k: train_step_rate(build(), shape, batch, device, bf, cl, steps, warmup) for k, (bf, cl) in variants.items()}
        if compile_:
            rates["bf16+channels_last+compile"] = train_step_rate(torch.compile(build()), shape, batch, device, True, True, steps, warmup)
        cells = ", ".join(f"{k} {v:.0f}/s ({v / base:.2f}x)" for k, v in rates.items())
        lines.append(f"{name:26s} batch {batch}: fp32 {base:.0f} frames/s; {cells}")
    return lines


def streaming_rows(device: torch.device, quick: bool) -> list[str]:
    """Per-step latency of the scleral LSTM on one 20-step window, and a batch of windows, vs the CPU."""
    from models.scleral.warning_module import WarningModule

    torch.manual_seed(0)
    module = WarningModule("lstm", {}, 3).eval()
    steps, batch = (20, 64) if quick else (500, 4096)

    def per_step(dev: torch.device) -> tuple[float, float]:
        net = module.to(dev)
        one = torch.randn(1, 20, 3, device=dev)
        many = torch.randn(batch, 20, 3, device=dev)
        with torch.no_grad():
            for _ in range(5):
                net(one)
            sync(dev)
            t0 = time.perf_counter()
            for _ in range(steps):
                net(one)
            sync(dev)
            step_ms = (time.perf_counter() - t0) / steps * 1e3
            net(many)
            sync(dev)
            t0 = time.perf_counter()
            net(many)
            sync(dev)
            return step_ms, batch / (time.perf_counter() - t0)

    cpu_step, cpu_batch = per_step(torch.device("cpu"))
    dev_step, dev_batch = per_step(device)
    return [f"streaming LSTM one window : {device.type} {dev_step:.3f} ms/step vs cpu {cpu_step:.3f} ms ({cpu_step / dev_step:.2f}x); "
            f"{batch} windows: {dev_batch:.0f}/s vs cpu {cpu_batch:.0f}/s ({dev_batch / cpu_batch:.2f}x)"]


def palpation_fold(device: torch.device, size: str, epochs: int, weights: str, train_operators: str, data_dir: Path,
                   timeout_s: float = 3600.0) -> list[str]:
    """One Table II fold at ``size`` through train.py on ``device`` (bf16-mixed): ``train_operators`` train
    (10 % of their recordings validate), the others test; the simulated store goes to ``data_dir``."""
    with tempfile.TemporaryDirectory() as tmp:
        variant = ("{Dense-BiLSTM: {overrides: ['model.backbone=densenet201', 'model.input_size=224'], protocol: {name: holdout, "
                   f"group_col: operator, train_groups: [{train_operators}], val_fraction: 0.1}}}}}}")
        args = [sys.executable, "train.py", "experiment=palpation_table2_paper", f"size={size}",
                "trainer=gpu" if device.type == "cuda" else "trainer=cpu", "++trainer.precision=bf16-mixed", f"trainer.max_epochs={epochs}",
                "callbacks.early_stopping_patience=0",
                "~protocol.variants", f"+protocol.variants={variant}", f"model.weights={weights}", "torch_threads=0",
                f"paths.root={tmp}", f"paths.data_dir={data_dir}", f"tracking.uri=sqlite:///{tmp}/mlflow.db",
                "trainer.enable_progress_bar=false", f"hydra.run.dir={tmp}/out"]
        t0 = time.perf_counter()
        try:
            proc = subprocess.run(args, cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True, text=True,
                                  timeout=timeout_s)
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"palpation Table II fold: not done after {timeout_s:.0f} s (--fold-timeout)") from None
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise RuntimeError(f"palpation Table II fold failed after {wall:.0f} s: {proc.stderr[-1500:]}")
        metrics = json.loads((Path(tmp) / "reports" / "metrics" / "palpation_table2_paper.json").read_text())
        overall = {k: round(v, 4) for k, v in metrics.items()          # e.g. Dense-BiLSTM/rmse_fz.mean: over every test recording
                   if k.endswith(".mean") and k.rpartition("/")[2].count(".") == 1 and k.rpartition("/")[2].startswith(("rmse", "r2"))}
        return [f"palpation Table II fold    : one fold (trained on {train_operators}) of Dense-BiLSTM at size={size} ({epochs} epochs, "
                f"bf16-mixed, weights={weights}) in {wall:.0f} s (simulation and feature cache included): {overall}"]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cuda", help="cuda (default) or cpu (a dry run of parts 1-2)")
    ap.add_argument("--quick", action="store_true", help="tiny inputs and few steps")
    ap.add_argument("--compile", action="store_true", help="also torch.compile the bf16 channels-last models")
    ap.add_argument("--fold", action="store_true", help="also train one palpation Table II fold (paper size)")
    ap.add_argument("--size", default="paper", help="simulator size of the fold (paper; smoke in tests)")
    ap.add_argument("--epochs", type=int, default=20, help="epochs of the fold")
    ap.add_argument("--train-operators", default="O1,O2,O3", help="operators the fold trains on (the others test)")
    ap.add_argument("--data-dir", type=Path, default=ROOT / "data", help="where the fold's simulated store is kept")
    ap.add_argument("--fold-timeout", type=float, default=3600.0, help="seconds the fold may take")
    ap.add_argument("--weights", default="none", help="backbone weights of the fold: none | imagenet (hub: needs a network) | a path")
    args = ap.parse_args(argv)
    if args.device == "cuda" and not torch.cuda.is_available():
        print("gpu-check: no CUDA device on this machine (torch.cuda.is_available() is False); nothing was measured")
        return 0
    device = torch.device(args.device)
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu"
    print(f"gpu-check on {name}: torch {torch.__version__}, CUDA {torch.version.cuda}, bf16 supported "
          f"{torch.cuda.is_bf16_supported() if device.type == 'cuda' else 'n/a'}")
    for line in vision_rows(device, args.quick, args.compile) + streaming_rows(device, args.quick):
        print(line, flush=True)
    if args.fold:
        try:
            lines = palpation_fold(device, args.size, args.epochs, args.weights, args.train_operators, args.data_dir, args.fold_timeout)
        except RuntimeError as exc:
            print(f"gpu-check: {exc}", file=sys.stderr)
            return 1
        for line in lines:
            print(line, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
