"""Statistics of model-comparison tables: repeated-measures ANOVA over folds (statsmodels'
AnovaRM; no sphericity correction), Bonferroni-corrected paired t-tests against a reference model
(scipy), and the significance mark."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats
from statsmodels.stats.anova import AnovaRM


@dataclass(frozen=True)
class Comparison:
    condition: str
    t: float
    p: float           # Bonferroni-corrected (multiplied by the number of comparisons, capped at 1)
    n: int


def rm_anova(values: pd.DataFrame, subject: str = "fold", condition: str = "variant", value: str = "value") -> tuple[float, float]:
    """F and p of the condition's main effect; subjects missing a condition are dropped (complete cases)."""
    wide = values.pivot_table(index=subject, columns=condition, values=value)
    wide = wide.dropna()
    if wide.shape[0] < 2 or wide.shape[1] < 2:
        return float("nan"), float("nan")
    long = wide.reset_index().melt(id_vars=subject, var_name=condition, value_name=value)
    res = AnovaRM(long, depvar=value, subject=subject, within=[condition]).fit()
    row = res.anova_table.iloc[0]
    return float(row["F Value"]), float(row["Pr > F"])


def paired_vs_reference(values: pd.DataFrame, reference: str, subject: str = "fold", condition: str = "variant",
                        value: str = "value") -> dict[str, Comparison]:
    """Paired t-test of every other condition against ``reference`` over common subjects,
    Bonferroni-corrected for the number of comparisons."""
    wide = values.pivot_table(index=subject, columns=condition, values=value)
    others = [c for c in wide.columns if c != reference]
    out = {}
    for c in others:
        pair = wide[[reference, c]].dropna()
        if len(pair) < 2 or np.allclose(pair[reference], pair[c]):
            out[c] = Comparison(c, float("nan"), float("nan"), len(pair))
            continue
        t, p = stats.ttest_rel(pair[c], pair[reference])
        out[c] = Comparison(c, float(t), float(min(1.0, p * len(others))), len(pair))
    return out


def mark(p: float, alpha: float = 0.05) -> str:
    return "*" if p == p and p < alpha else ""
