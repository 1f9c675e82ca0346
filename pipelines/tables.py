"""Results tables: mean +- SD aggregation over folds, Markdown / CSV / LaTeX files, written
atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from datasets.store.writer import atomic_write_text


def aggregate(fold_metrics: list[dict[str, float]]) -> dict[str, float]:
    """Per metric over folds: ``<m>.mean`` and ``<m>.sd`` (sample SD; no SD for a single fold)."""
    keys = sorted({k for m in fold_metrics for k in m})
    out: dict[str, float] = {}
    for k in keys:
        vals = np.array([m[k] for m in fold_metrics if k in m and m[k] == m[k]], dtype=float)
        if len(vals) == 0:
            continue
        out[f"{k}.mean"] = float(vals.mean())
        if len(vals) > 1:
            out[f"{k}.sd"] = float(vals.std(ddof=1))
    return out


def mean_sd(mean: float, sd: float | None, digits: int = 3) -> str:
    """'0.912 +- 0.031' ('-' when missing)."""
    if mean is None or mean != mean:
        return "-"
    if sd is None or sd != sd:
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {sd:.{digits}f}"


def write_table(df: pd.DataFrame, stem: str | Path, title: str = "", footnote: str = "") -> list[Path]:
    """Write ``<stem>.md``, ``<stem>.csv`` and ``<stem>.tex``; return the paths."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    md = (f"### {title}\n\n" if title else "") + df.to_markdown(index=False) + (f"\n\n{footnote}\n" if footnote else "\n")
    paths = [stem.with_suffix(".md"), stem.with_suffix(".csv"), stem.with_suffix(".tex")]
    atomic_write_text(paths[0], md)
    atomic_write_text(paths[1], df.to_csv(index=False))
    atomic_write_text(paths[2], df.to_latex(index=False, escape=True))
    return paths
