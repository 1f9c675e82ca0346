"""Evaluation protocols: a manifest in, folds of recording ids out. Splits are on recordings (or
groups of them), never on windows; every protocol is deterministic for a seed."""

from __future__ import annotations

import logging
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pandas as pd
from sklearn.model_selection import GroupKFold, StratifiedGroupKFold

from models.registry import Registry

log = logging.getLogger(__name__)

PROTOCOLS: Registry = Registry("protocol")


@dataclass(frozen=True)
class Fold:
    """One fold: recording ids for training, validation (model selection) and test."""

    name: str
    train: tuple[str, ...]
    val: tuple[str, ...]
    test: tuple[str, ...]

    def as_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def _split_validation(manifest: pd.DataFrame, train_ids: list[str], group_col: str, val_fraction: float, seed: int) -> tuple[list[str], list[str]]:
    """Hold out ``val_fraction`` of the training groups (at least one when > 0) for validation."""
    if val_fraction <= 0:
        return sorted(train_ids), []
    sub = manifest[manifest["recording_id"].isin(train_ids)]
    groups = np.array(sorted(sub[group_col].astype(str).unique()))
    if len(groups) < 2:
        raise ValueError(f"cannot hold out validation groups: only {len(groups)} '{group_col}' group(s) in training")
    rng = np.random.default_rng(seed)
    n_val = min(len(groups) - 1, max(1, int(round(val_fraction * len(groups)))))
    val_groups = set(rng.choice(groups, n_val, replace=False))
    is_val = sub[group_col].astype(str).isin(val_groups)
    return sorted(sub.loc[~is_val, "recording_id"]), sorted(sub.loc[is_val, "recording_id"])


@PROTOCOLS.register("holdout")
def holdout_by_group(
    manifest: pd.DataFrame, group_col: str, train_groups: list[Any], val_fraction: float = 0.2,
    val_group_col: str = "recording_id", seed: int = 0, **_: Any,
) -> list[Fold]:
    """Train on the recordings whose ``group_col`` is in ``train_groups``, test on all others (the
    scleral paper: train on one user, test on the other users)."""
    _require(manifest, group_col)
    train_set = {str(g) for g in train_groups}
    in_train = manifest[group_col].astype(str).isin(train_set)
    if not in_train.any():
        raise ValueError(f"no recording has {group_col} in {sorted(train_set)}; values: {sorted(manifest[group_col].astype(str).unique())}")
    if in_train.all():
        raise ValueError(f"every recording has {group_col} in {sorted(train_set)}: nothing left to test")
    train, val = _split_validation(manifest, list(manifest.loc[in_train, "recording_id"]), val_group_col, val_fraction, seed)
    return [Fold("holdout", tuple(train), tuple(val), tuple(sorted(manifest.loc[~in_train, "recording_id"])))]


@PROTOCOLS.register("group_kfold")
def group_kfold(
    manifest: pd.DataFrame, group_col: str, n_splits: int = 5, stratify_col: str | None = None,
    val_fraction: float = 0.2, val_group_col: str | None = None, seed: int = 0, **_: Any,
) -> list[Fold]:
    """K folds over groups (every group tested exactly once), shuffled by ``seed``; stratified on
    ``stratify_col`` when given (scikit-learn's StratifiedGroupKFold)."""
    _require(manifest, group_col)
    groups = manifest[group_col].astype(str).to_numpy()
    if len(set(groups)) < n_splits:
        raise ValueError(f"{n_splits} folds need at least {n_splits} '{group_col}' groups, found {len(set(groups))}")
    ids = manifest["recording_id"].to_numpy()
    if stratify_col:
        _require(manifest, stratify_col)
        smallest = manifest.groupby(stratify_col)[group_col].nunique().min()
        if smallest < n_splits:
            log.warning("group_kfold: a '%s' class has %d group(s) < %d folds; folds are not stratified", stratify_col, smallest, n_splits)
            stratify_col = None
    if stratify_col:
        splitter = StratifiedGroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
        splits = splitter.split(ids, manifest[stratify_col].astype(str), groups)
    else:
        splitter = GroupKFold(n_splits=n_splits, shuffle=True, random_state=seed)
        splits = splitter.split(ids, groups=groups)
    folds = []
    for k, (tr, te) in enumerate(splits):
        train, val = _split_validation(manifest, list(ids[tr]), val_group_col or group_col, val_fraction, seed + k)
        folds.append(Fold(f"fold{k}", tuple(train), tuple(val), tuple(sorted(ids[te]))))
    return folds


def build_folds(manifest: pd.DataFrame, protocol_cfg: dict[str, Any], seed: int) -> list[Fold]:
    """Folds of the protocol named in ``protocol_cfg['name']``."""
    cfg = dict(protocol_cfg)
    name = cfg.pop("name")
    return PROTOCOLS.build(name, manifest=manifest, seed=seed, **cfg)


def _require(manifest: pd.DataFrame, col: str) -> None:
    if col not in manifest.columns:
        raise KeyError(f"manifest has no column '{col}'; columns: {list(manifest.columns)}")
