"""Sample rates of a store, shared by the families whose tasks count in samples: rates that agree
within a relative tolerance, the one rate of a set of recordings (a store of mixed rates refused,
naming one recording of each), and a configured rate checked against the store's."""

from __future__ import annotations

from typing import Any

from core.errors import DataValidationError

RATE_TOLERANCE = 0.005   # relative: rates closer than 0.5 % are one rate (a median over a jittery clock)


def same_rate(a: float, b: float, tolerance: float = RATE_TOLERANCE) -> bool:
    """Whether two sample rates (Hz) agree within the relative ``tolerance``."""
    return abs(float(a) - float(b)) <= tolerance * max(abs(float(a)), abs(float(b)))


def refuse_mixed_rates(path: str, rates: dict[str, float], why: str) -> float:
    """The first rate (Hz) of ``rates`` (recording -> Hz) when all agree; else a located error that
    lists each rate with a recording of it, then ``why`` (what the task needs, what to do)."""
    if not rates:
        raise DataValidationError(path, "no recordings: no sample rate", field="rate_hz")
    groups: dict[float, list[str]] = {}
    for rid, rate in rates.items():
        key = next((r for r in groups if same_rate(r, rate)), rate)
        groups.setdefault(key, []).append(rid)
    if len(groups) > 1:
        desc = "; ".join(f"{r:g} Hz: {len(g)} recording(s), e.g. '{g[0]}'" for r, g in sorted(groups.items()))
        raise DataValidationError(path, f"recordings of different sample rates ({desc}): {why}", field="rate_hz")
    return float(next(iter(groups)))


def check_configured_rate(path: str, dataset_cfg: Any, rate: float, channel: str) -> float:
    """``rate`` (the store's, from ``channel``'s rate_hz); a ``dataset.sample_rate_hz`` that
    contradicts it is refused, naming both."""
    configured = dataset_cfg.get("sample_rate_hz")
    if configured is not None and not same_rate(float(configured), rate):
        raise DataValidationError(
            path, f"dataset.sample_rate_hz={float(configured):g} contradicts the store, recorded at {rate:g} Hz (the '{channel}' "
            f"channel's rate_hz); the rate comes from the store: drop the setting (dataset.sample_rate_hz=null) or set "
            f"dataset.sample_rate_hz={rate:g}", field="sample_rate_hz")
    return rate
