"""Tuning of the untrained warning baselines on the fold's validation recordings (never on test).

A model config may carry ``tune``:

- ``level: f1``: the alarm level ``level_mN`` is the cut of the baseline's score (mN) with the best
  window F1 against the label on the validation windows;
- ``grid: {name: [values]}``: every combination of these net arguments is tried (e.g. the Kalman
  process noise ``accel_psd``), the one with the best validation F1 (at its tuned or fixed level) kept.

The chosen values are returned as net arguments, so the built module (and its checkpoint) carries them.
"""

from __future__ import annotations

import itertools
import logging
from collections.abc import Callable
from typing import Any

import numpy as np
import torch
from sklearn.metrics import f1_score

from core.errors import ConfigError
from models.decision_cut import best_f1_cut

log = logging.getLogger(__name__)

__all__ = ["best_f1_cut", "tune_on_validation", "validation_windows"]


def validation_windows(dm: Any) -> tuple[torch.Tensor, np.ndarray]:
    """Raw (N, L, C) windows and (N,) labels of the datamodule's validation recordings."""
    if not dm.ids.get("val"):
        raise ConfigError("tuning a baseline needs validation recordings (protocol.val_fraction > 0)")
    xs, ys = [], []
    for batch in dm.val_dataloader():
        xs.append(batch["x"])
        ys.append(batch["y"])
    return torch.cat(xs), torch.cat(ys).numpy().astype(int)


def tune_on_validation(tune_cfg: dict[str, Any], net_kwargs: dict[str, Any], build: Callable[[dict[str, Any]], Any], dm: Any) -> dict[str, Any]:
    """Net arguments chosen on ``dm``'s validation windows. ``build(kwargs)`` returns a module with
    ``score(x)`` (mN) and ``forward(x)`` (logit); ``net_kwargs`` are the fixed arguments."""
    x, y = validation_windows(dm)
    grid = {k: list(v) for k, v in (tune_cfg.get("grid") or {}).items()}
    names = list(grid)
    best: tuple[float, dict[str, Any]] | None = None
    for values in itertools.product(*(grid[n] for n in names)):
        kwargs = {**net_kwargs, **dict(zip(names, values, strict=True))}
        module = build(kwargs).eval()
        with torch.inference_mode():
            if tune_cfg.get("level") == "f1":
                level, f1 = best_f1_cut(module.score(x).numpy(), y)
                kwargs["level_mN"] = level
            else:
                f1 = float(f1_score(y, (module(x) > 0).numpy().astype(int), zero_division=0))
        log.info("validation F1 %.4f at %s", f1, {k: kwargs[k] for k in names + (["level_mN"] if "level_mN" in kwargs else [])})
        if best is None or f1 > best[0]:
            best = (f1, kwargs)
    assert best is not None
    return best[1]
