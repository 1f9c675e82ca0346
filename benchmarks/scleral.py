"""Scleral benchmarks (``make bench``):

1. Lightning epoch time / plain PyTorch loop, same LSTM and data (goal <= 1.10).
2. Windows per second from the store (WindowSet) / naive per-window copy (open, read, slice).
3. Streaming-step latency on one core (goal < 0.5 ms per 200 Hz sample).
4. mlflow logging time as a share of training time (goal <= 2 %).
"""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import h5py
import lightning as L
import numpy as np
import torch
from lightning.pytorch.loggers import MLFlowLogger
from torch.utils.data import DataLoader

from datasets.scleral.datamodule import ScleralWarningDataModule, WarningTaskSpec, scleral_features
from datasets.scleral.generate import simulate_store
from datasets.store import open_store
from datasets.windows import WindowSet, WindowSpec, window_ends
from models.scleral.streaming import StreamingWarningPredictor
from models.scleral.warning_module import WarningModule

SPEC = WarningTaskSpec(200.0, WindowSpec(20, 5), horizon=100, threshold_mN=160.0, fraction=0.1, train_step=5, eval_step=5)


def make_store(tmp: Path, trials: int) -> Path:
    return simulate_store(tmp / "bench.h5", "U0", trials, ["U1"], 2, seed=3, progress=False)


def data_module(store_path: Path) -> ScleralWarningDataModule:
    store = open_store(store_path)
    ids = store.recording_ids
    dm = ScleralWarningDataModule(store, ids[:-2], [], ids[-2:], SPEC, batch_size=500, shuffle=False)
    dm.setup()
    return dm


def plain_epoch(module: WarningModule, loader: DataLoader, opt: torch.optim.Optimizer) -> None:
    module.train()
    for batch in loader:
        opt.zero_grad(set_to_none=True)
        loss = module._loss(module(batch["x"]), batch["y"])
        loss.backward()
        opt.step()


class EpochTimer(L.Callback):
    def __init__(self) -> None:
        self.times: list[float] = []

    def on_train_epoch_start(self, trainer, pl_module) -> None:
        self._t = time.perf_counter()

    def on_train_epoch_end(self, trainer, pl_module) -> None:
        self.times.append(time.perf_counter() - self._t)


def bench_lightning_overhead(dm: ScleralWarningDataModule, epochs: int) -> dict[str, float]:
    torch.manual_seed(0)
    plain = WarningModule("lstm", {}, 3, lr=1e-3)
    plain.set_normalizer(dm.mean, dm.std)
    opt = torch.optim.Adam(plain.parameters(), lr=1e-3)
    loader = dm.train_dataloader()
    plain_epoch(plain, loader, opt)  # warm-up
    plain_times = []
    for _ in range(epochs):
        t0 = time.perf_counter()
        plain_epoch(plain, loader, opt)
        plain_times.append(time.perf_counter() - t0)
    torch.manual_seed(0)
    lit = WarningModule("lstm", {}, 3, lr=1e-3)
    lit.set_normalizer(dm.mean, dm.std)
    timer = EpochTimer()
    trainer = L.Trainer(
        max_epochs=epochs + 1,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        callbacks=[timer],
        accelerator="cpu",
        limit_val_batches=0,
    )
    trainer.fit(lit, train_dataloaders=loader)
    lit_times = timer.times[1:]
    p, q = statistics.median(plain_times), statistics.median(lit_times)
    return {"plain_epoch_s": p, "lightning_epoch_s": q, "ratio": q / p}


def bench_windows(store_path: Path, n_windows: int) -> dict[str, float]:
    store = open_store(store_path)
    ids = store.recording_ids
    spec = SPEC.history

    def load(rid):
        f = scleral_features(store.read(rid, "force"))
        return f, f[:, 2].copy(), window_ends(len(f), spec, SPEC.horizon, 1)

    t0 = time.perf_counter()
    ws = WindowSet(ids, load, spec)
    rng = np.random.default_rng(0)
    order = rng.permutation(len(ws))[:n_windows]
    batches = [ws.__getitems__(order[i : i + 512]) for i in range(0, len(order), 512)]
    fast = torch.cat([b["x"] for b in batches])
    t_fast = time.perf_counter() - t0

    t0 = time.perf_counter()
    naive = []
    for i in order:
        rec, t = ws.index[i]
        with h5py.File(store_path, "r") as h5:  # naive: open, read the whole recording, slice one window
            f = scleral_features(h5["recordings"][ids[rec]]["force"][()])
        naive.append(f[t + spec.offsets])
    t_naive = time.perf_counter() - t0
    assert np.array_equal(fast.numpy(), np.stack(naive)), "fast and naive windows differ"
    return {"windows": float(len(order)), "store_windows_per_s": len(order) / t_fast, "naive_windows_per_s": len(order) / t_naive, "ratio": t_naive / t_fast}


def bench_streaming(dm: ScleralWarningDataModule, steps: int) -> dict[str, float]:
    torch.set_num_threads(1)
    module = WarningModule("lstm", {}, 3)
    module.set_normalizer(dm.mean, dm.std)
    force = np.concatenate([dm.store.read(r, "force") for r in dm.ids["test"]])[:steps]
    out = {}
    for emit, label in ((5, "40Hz"), (1, "200Hz")):
        pred = StreamingWarningPredictor(module, 20, 5, emit)
        for f in force[:200]:
            pred.update(f)
        pred.reset()
        lat = np.empty(len(force))
        for k, f in enumerate(force):
            t0 = time.perf_counter()
            pred.update(f)
            lat[k] = time.perf_counter() - t0
        out[f"mean_ms_{label}"] = float(lat.mean() * 1e3)
        out[f"p99_ms_{label}"] = float(np.percentile(lat, 99) * 1e3)
        out[f"ratio_to_budget_{label}"] = float(lat.mean() * 1e3 / 0.5)
    torch.set_num_threads(torch.get_num_threads())
    return out


class TimedMLFlowLogger(MLFlowLogger):
    logged_s = 0.0

    def log_metrics(self, metrics, step=None):
        t0 = time.perf_counter()
        super().log_metrics(metrics, step)
        TimedMLFlowLogger.logged_s += time.perf_counter() - t0


def bench_mlflow_share(dm: ScleralWarningDataModule, epochs: int, tmp: Path) -> dict[str, float]:
    uri = f"sqlite:///{tmp}/bench_mlflow.db"
    logger = TimedMLFlowLogger(experiment_name="bench", tracking_uri=uri)
    _ = logger.experiment  # create the store before timing
    TimedMLFlowLogger.logged_s = 0.0
    module = WarningModule("lstm", {}, 3, lr=1e-3)
    module.set_normalizer(dm.mean, dm.std)
    trainer = L.Trainer(
        max_epochs=epochs,
        logger=logger,
        enable_checkpointing=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        accelerator="cpu",
        log_every_n_steps=10,
    )
    t0 = time.perf_counter()
    trainer.fit(module, train_dataloaders=dm.train_dataloader(), val_dataloaders=dm.test_dataloader())
    total = time.perf_counter() - t0
    from mlflow.tracking import MlflowClient

    client = MlflowClient(uri)
    run = client.create_run(logger.experiment_id)
    t0 = time.perf_counter()
    for i in range(50):
        client.log_metric(run.info.run_id, "m", float(i), step=i)
    per_call = (time.perf_counter() - t0) / 50
    return {"fit_s": total, "logging_s": TimedMLFlowLogger.logged_s, "share": TimedMLFlowLogger.logged_s / total, "log_metric_ms_per_call": per_call * 1e3}


def rows(tmp: Path, quick: bool) -> list[tuple[str, float, str, str]]:
    trials, epochs, n_win, steps = (3, 1, 300, 400) if quick else (16, 3, 3000, 6000)
    store_path = make_store(tmp, trials)
    dm = data_module(store_path)
    rows = []
    r = bench_lightning_overhead(dm, epochs)
    rows.append(("Lightning epoch / plain PyTorch epoch", r["ratio"], "<= 1.10", f"{r['lightning_epoch_s']:.3f} s vs {r['plain_epoch_s']:.3f} s"))
    r = bench_windows(store_path, n_win)
    rows.append(
        (
            "store windows/s / naive per-window copy",
            r["ratio"],
            ">= 1 (higher is better)",
            f"{r['store_windows_per_s']:.0f} vs {r['naive_windows_per_s']:.0f} windows/s",
        )
    )
    r = bench_streaming(dm, steps)
    rows.append(
        ("streaming step @40 Hz emit / 0.5 ms budget", r["ratio_to_budget_40Hz"], "< 1", f"mean {r['mean_ms_40Hz']:.3f} ms, p99 {r['p99_ms_40Hz']:.3f} ms")
    )
    rows.append(
        (
            "streaming step @200 Hz emit / 0.5 ms budget",
            r["ratio_to_budget_200Hz"],
            "< 1",
            f"mean {r['mean_ms_200Hz']:.3f} ms, p99 {r['p99_ms_200Hz']:.3f} ms",
        )
    )
    r = bench_mlflow_share(dm, epochs, tmp)
    rows.append(
        (
            "mlflow logging time / training time",
            r["share"],
            "<= 0.02",
            f"{r['logging_s']:.3f} s of {r['fit_s']:.2f} s; one log_metric call {r['log_metric_ms_per_call']:.2f} ms",
        )
    )
    return rows

