"""Results tables: mean +- SD aggregation over folds, Markdown / CSV / LaTeX files, written
atomically."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from core.files import atomic_write_text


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


def convergence_note(runs: dict[str, dict[str, float]]) -> str:
    """The footnote sentence on training budgets of the experiments behind a table: ``runs`` maps an
    experiment name to its parent run's metrics (``convergence.folds_trained`` / ``folds_still_improving``,
    written by the fold loop); '' when none trained a network."""
    trained = {n: m for n, m in runs.items() if m.get("convergence.folds_trained")}
    if not trained:
        return ""
    total = int(sum(m["convergence.folds_trained"] for m in trained.values()))
    hit = {n: int(m.get("convergence.folds_still_improving", 0)) for n, m in trained.items()}
    if not any(hit.values()):
        return f"Convergence: none of the {total} trained folds ended at its step / epoch budget while its validation metric still improved."
    where = ", ".join(f"{n} {k}" for n, k in sorted(hit.items()) if k)
    return (f"Convergence: {sum(hit.values())} of {total} trained folds ended at their budget while the validation metric "
            f"still improved ({where}): those rows are under-trained.")


def fold_convergence(folds: list[tuple[str, dict[str, float]]]) -> dict[str, float]:
    """``convergence.folds_trained`` / ``folds_still_improving`` from per-fold metrics (as the parent run has them)."""
    trained = [m for _, m in folds if "convergence.n_still_improving" in m]
    return {"convergence.folds_trained": float(len(trained)),
            "convergence.folds_still_improving": float(sum(m["convergence.n_still_improving"] > 0 for m in trained))}

