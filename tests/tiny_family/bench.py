"""The tiny family's benchmark (``make bench`` with its config folder): the network's batched
prediction against a Python loop over the same samples, in the same process."""

from __future__ import annotations

import time
from pathlib import Path

import torch

from .models import TinyNet


def rows(tmp: Path, quick: bool) -> list[tuple[str, float, str, str]]:
    net = TinyNet().eval()
    x = torch.randn(200 if quick else 5000, 1)
    with torch.inference_mode():
        t0 = time.perf_counter()
        for i in range(len(x)):
            net(x[i:i + 1])
        loop = time.perf_counter() - t0
        t0 = time.perf_counter()
        net(x)
        batched = time.perf_counter() - t0
    return [("batched vs per-sample prediction", loop / max(batched, 1e-9), "> 1 (faster)", f"{len(x)} samples")]
