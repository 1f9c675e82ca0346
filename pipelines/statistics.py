"""Statistics of model-comparison tables: repeated-measures ANOVA over folds (statsmodels'
AnovaRM; no sphericity correction), Bonferroni-corrected paired t-tests against a reference model
(scipy), the significance mark, and Wilson intervals of success rates."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats
from statsmodels.stats.anova import AnovaRM

from core.errors import ConfigError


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


@dataclass(frozen=True)
class Margin:
    """How much a model beats a baseline over paired units (folds, users, recordings): the mean of
    the paired differences (model - baseline, sign flipped when lower is better, so a positive margin
    always means the model is better), their sample SD, the paired t-test's p (two-sided, scipy) and n."""

    diff: float
    sd: float
    p: float
    n: int

    def describe(self, digits: int = 3, unit: str = "") -> str:
        """'+0.042 ± 0.013 (paired t, p = 0.021, n = 5)'; '-' when there is nothing to compare."""
        if self.n == 0 or self.diff != self.diff:
            return "-"
        sd = f" ± {self.sd:.{digits}f}" if self.sd == self.sd else ""
        p = f"p = {self.p:.3g}, " if self.p == self.p else ""
        return f"{self.diff:+.{digits}f}{unit}{sd} (paired t, {p}n = {self.n})"


def paired_margin(model: pd.Series | dict, baseline: pd.Series | dict, higher_is_better: bool = True) -> Margin:
    """The margin of ``model`` over ``baseline``: both map a unit (fold, user) to a metric value;
    units missing or NaN in either are dropped. With one unit there is no SD and no test (NaN)."""
    a, b = pd.Series(model, dtype=float), pd.Series(baseline, dtype=float)
    both = pd.concat([a.rename("m"), b.rename("b")], axis=1, join="inner").dropna()
    if both.empty:
        return Margin(float("nan"), float("nan"), float("nan"), 0)
    d = (both["m"] - both["b"]).to_numpy() * (1.0 if higher_is_better else -1.0)
    if len(d) < 2:
        return Margin(float(d.mean()), float("nan"), float("nan"), len(d))
    sd = float(d.std(ddof=1))
    p = float(stats.ttest_rel(both["m"], both["b"]).pvalue) if sd > 0 else float("nan")  # no spread: no test
    return Margin(float(d.mean()), sd, p, len(d))


def best_row(values: dict[str, float], higher_is_better: bool = True) -> str | None:
    """The name with the best value (NaN ignored); None when all are missing."""
    finite = {k: v for k, v in values.items() if v == v}
    if not finite:
        return None
    return (max if higher_is_better else min)(finite, key=finite.get)


def wilson_interval(successes: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval (low, high) of a success rate ``successes / n`` (Wilson 1927; the
    interval of statsmodels' ``proportion_confint(method="wilson")``); (NaN, NaN) when n = 0."""
    if n <= 0:
        return float("nan"), float("nan")
    if not 0 <= successes <= n:
        raise ConfigError(f"successes {successes} outside 0..{n}")
    z = float(stats.norm.ppf(0.5 + level / 2))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return float(max(0.0, centre - half)), float(min(1.0, centre + half))


def rate_with_interval(successes: int, n: int, level: float = 0.95) -> str:
    """'67% (2/3) [21-94]': the rate, the counts and the Wilson interval in percent; '-' when n = 0."""
    if n <= 0:
        return "-"
    lo, hi = wilson_interval(successes, n, level)
    return f"{100 * successes / n:.0f}% ({successes}/{n}) [{100 * lo:.0f}-{100 * hi:.0f}]"


def intervals_separate(a: tuple[float, float], b: tuple[float, float]) -> int:
    """+1 when interval ``a`` lies wholly above ``b``, -1 wholly below, 0 when they overlap."""
    if a[0] > b[1]:
        return 1
    if a[1] < b[0]:
        return -1
    return 0
