"""A run's metrics files: every value (per fold, per user, per cell) in ``paths.metrics_file``, a plain
output, and a headline file of at most ``HEADLINE_MAX`` keys (the table's columns) in
``paths.headline_file`` (below ``reports/metrics/headline/``), the one DVC declares as the stage's metric,
so ``dvc metrics show`` / ``diff`` fit a terminal."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping
from fnmatch import fnmatchcase
from pathlib import Path

from core.files import atomic_write_text

HEADLINE_MAX = 20


def headline_path(metrics_file: str | Path) -> Path:
    """The headline file beside a metrics file given without one: ``<dir>/x.json`` -> ``<dir>/headline/x.json``."""
    p = Path(metrics_file)
    return p.parent / "headline" / p.name


def select_headline(metrics: Mapping[str, float], patterns: Iterable[str]) -> dict[str, float]:
    """The keys matching ``patterns`` (exact names or fnmatch globs, in pattern order, each key once),
    at most ``HEADLINE_MAX``; no patterns: every key if that many fit, else the sorted first ones. A
    value that is not a finite number is left out (a NaN never equals itself: ``dvc metrics diff``
    would list it as changed on every run)."""
    patterns = list(patterns)
    metrics = {k: v for k, v in metrics.items() if isinstance(v, (int, float)) and math.isfinite(v)}
    if not patterns:
        return {k: metrics[k] for k in sorted(metrics)[:HEADLINE_MAX]}
    out: dict[str, float] = {}
    for pat in patterns:
        for k in sorted(metrics) if any(c in pat for c in "*?[") else [pat]:
            if k in metrics and k not in out and fnmatchcase(k, pat):
                out[k] = metrics[k]
            if len(out) == HEADLINE_MAX:
                return out
    return out


def write_metrics(metrics_file: str | Path, metrics: Mapping[str, float], headline: Iterable[str] = (),
                  digits: int | None = None, headline_file: str | Path | None = None) -> tuple[Path, Path]:
    """Write all ``metrics`` to ``metrics_file`` and the ``headline`` selection to ``headline_file``
    (default: ``headline_path(metrics_file)``; JSON, sorted keys; ``digits``: rounding of both).
    Returns (full path, headline path)."""
    values = {k: (round(float(v), digits) if digits is not None else v) for k, v in metrics.items()}
    full = Path(metrics_file)
    head = Path(headline_file) if headline_file is not None else headline_path(metrics_file)
    atomic_write_text(full, json.dumps(values, indent=1, sort_keys=True))
    atomic_write_text(head, json.dumps(select_headline(values, headline), indent=1, sort_keys=True))
    return full, head
