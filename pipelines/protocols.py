"""Evaluation protocols: a manifest in, folds of recording ids out. Splits are on recordings (or
groups of them), never on windows; every protocol is deterministic for a seed."""

from __future__ import annotations

import inspect
import logging
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import pandas as pd
from sklearn.model_selection import GroupKFold, StratifiedGroupKFold

from core.errors import ConfigError, UnknownNameError
from core.registry import Registry
from datasets.seeding import named_seed

log = logging.getLogger(__name__)

PROTOCOLS: Registry = Registry("protocol")


@dataclass(frozen=True)
class Fold:
    """One fold: recording ids for training, validation (model selection) and test. A fold of the
    ``variants`` protocol also names its variant and the config overrides that make it."""

    name: str
    train: tuple[str, ...]
    val: tuple[str, ...]
    test: tuple[str, ...]
    variant: str = ""
    overrides: tuple[str, ...] = ()

    def as_dict(self) -> dict[str, Any]:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


def _split_validation(manifest: pd.DataFrame, train_ids: list[str], group_col: str, val_fraction: float, seed: int,
                      stratify_col: str | None = None) -> tuple[list[str], list[str]]:
    """Hold out ``val_fraction`` of the training groups (at least one when > 0) for validation.

    ``stratify_col``: the held-out groups cover its strata in proportion (largest remainders, at least
    one group of every stratum, never every group of one); a group's stratum is
    the column's maximum over its recordings, and a numeric column stratifies on > 0, or on > v when
    given as ``"<column>><v>"`` (e.g. ``abnormal_fraction``: whether a demonstration holds any abnormal
    force; ``peak_force_mN>160``: whether a trial crosses the unsafe level; so that a classifier of a
    rare event can be selected and its cut tuned on validation). A stratum of one group, or more
    strata than validation groups: a plain random draw, with a warning."""
    if val_fraction <= 0:
        return sorted(train_ids), []
    sub = manifest[manifest["recording_id"].isin(train_ids)]
    groups = np.array(sorted(sub[group_col].astype(str).unique()))
    if len(groups) < 2:
        raise ConfigError(f"cannot hold out validation groups: only {len(groups)} '{group_col}' group(s) in training")
    rng = np.random.default_rng(seed)
    n_val = min(len(groups) - 1, max(1, int(round(val_fraction * len(groups)))))
    strata = _group_strata(sub, group_col, stratify_col, groups) if stratify_col else None
    if strata is not None and (pd.Series(strata).value_counts().min() < 2 or len(set(strata)) > n_val):
        log.warning("validation split: %d '%s' groups in strata %s of '%s' cannot be stratified; a random draw",
                    len(groups), group_col, dict(pd.Series(strata).value_counts()), stratify_col)
        strata = None
    if strata is not None:
        # proportional allocation, at least one group per stratum (largest remainders fill up to n_val)
        names, counts = np.unique(strata, return_counts=True)
        share = n_val * counts / counts.sum()
        take = np.maximum(1, np.floor(share)).astype(int)
        for i in np.argsort(-(share - np.floor(share)), kind="stable"):
            if take.sum() >= n_val:
                break
            take[i] += 1 if take[i] < counts[i] - 1 else 0
        val_groups = set()
        for name, k in zip(names, take, strict=True):
            val_groups |= set(rng.choice(groups[strata == name], int(k), replace=False))
    else:
        val_groups = set(rng.choice(groups, n_val, replace=False))
    is_val = sub[group_col].astype(str).isin(val_groups)
    return sorted(sub.loc[~is_val, "recording_id"]), sorted(sub.loc[is_val, "recording_id"])


def _group_strata(sub: pd.DataFrame, group_col: str, stratify_col: str, groups: np.ndarray) -> np.ndarray:
    """The stratum of each of ``groups`` (sorted): the maximum of ``stratify_col`` over the group's recordings,
    ``> 0`` for a numeric column (``> v`` for ``"<column>><v>"``)."""
    name, _, above = stratify_col.partition(">")
    name = name.strip()
    try:
        level = float(above) if above.strip() else 0.0
    except ValueError:
        raise ConfigError(f"val_stratify_col '{stratify_col}': the level after '>' must be a number") from None
    _require(sub, name)
    col = sub[name]
    if above.strip() and not (pd.api.types.is_numeric_dtype(col) and not pd.api.types.is_bool_dtype(col)):
        raise ConfigError(f"val_stratify_col '{stratify_col}': column '{name}' is not numeric")
    values = (col > level) if pd.api.types.is_numeric_dtype(col) and not pd.api.types.is_bool_dtype(col) else col
    per_group = values.groupby(sub[group_col].astype(str)).max()
    return per_group.loc[list(groups)].astype(str).to_numpy()


def _unlink_from_test(manifest: pd.DataFrame, fold: Fold, link_col: str | None) -> Fold:
    """``fold`` without the training / validation recordings that share a ``link_col`` value (e.g.
    one physical pull filmed by two cameras: the same ``sequence``) with a test recording, so no
    test trial reaches training through another recording of it (the count removed is logged)."""
    if not link_col:
        return fold
    _require(manifest, link_col)
    link = dict(zip(manifest["recording_id"], manifest[link_col].astype(str), strict=True))
    tested = {link[r] for r in fold.test}
    train = tuple(r for r in fold.train if link[r] not in tested)
    val = tuple(r for r in fold.val if link[r] not in tested)
    dropped = len(fold.train) + len(fold.val) - len(train) - len(val)
    if dropped:
        log.info("fold %s: %d training/validation recordings share a '%s' with a test recording and are left out", fold.name, dropped, link_col)
    if not train:
        raise ConfigError(f"fold {fold.name}: every training recording shares a '{link_col}' with a test recording")
    return Fold(fold.name, train, val, fold.test, variant=fold.variant, overrides=fold.overrides)


@PROTOCOLS.register("holdout")
def holdout_by_group(
    manifest: pd.DataFrame, group_col: str, train_groups: list[Any], val_fraction: float = 0.2,
    val_group_col: str = "recording_id", seed: int = 0, val_stratify_col: str | None = None,
) -> list[Fold]:
    """Train on the recordings whose ``group_col`` is in ``train_groups``, test on all others (e.g.
    train on one user, test on the other users)."""
    _require(manifest, group_col)
    train_set = {str(g) for g in train_groups}
    in_train = manifest[group_col].astype(str).isin(train_set)
    if not in_train.any():
        raise ConfigError(f"no recording has {group_col} in {sorted(train_set)}; values: {sorted(manifest[group_col].astype(str).unique())}")
    if in_train.all():
        raise ConfigError(f"every recording has {group_col} in {sorted(train_set)}: nothing left to test")
    train, val = _split_validation(manifest, list(manifest.loc[in_train, "recording_id"]), val_group_col, val_fraction, seed,
                                   val_stratify_col)
    return [Fold("holdout", tuple(train), tuple(val), tuple(sorted(manifest.loc[~in_train, "recording_id"])))]


@PROTOCOLS.register("group_kfold")
def group_kfold(
    manifest: pd.DataFrame, group_col: str, n_splits: int = 5, stratify_col: str | None = None,
    val_fraction: float = 0.2, val_group_col: str | None = None, seed: int = 0, val_stratify_col: str | None = None,
) -> list[Fold]:
    """K folds over groups (every group tested exactly once), shuffled by ``seed``; stratified on
    ``stratify_col`` when given (scikit-learn's StratifiedGroupKFold)."""
    _require(manifest, group_col)
    groups = manifest[group_col].astype(str).to_numpy()
    if len(set(groups)) < n_splits:
        raise ConfigError(f"{n_splits} folds need at least {n_splits} '{group_col}' groups, found {len(set(groups))}")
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
        train, val = _split_validation(manifest, list(ids[tr]), val_group_col or group_col, val_fraction, seed + k, val_stratify_col)
        folds.append(Fold(f"fold{k}", tuple(train), tuple(val), tuple(sorted(ids[te]))))
    return folds


@PROTOCOLS.register("balanced_kfold")
def balanced_kfold(
    manifest: pd.DataFrame, balance_cols: list[str], n_splits: int = 5, val_fraction: float = 0.0, seed: int = 0,
) -> list[Fold]:
    """K folds of equal size (within one) balanced over each column of ``balance_cols`` (e.g.
    five subsets of 46 recordings balanced over task, tissue and operator).
    Greedy: recordings in a seeded random order, each to the fold with the fewest recordings, then
    the fewest of its task / tissue / operator values; then improving swaps."""
    for col in balance_cols:
        _require(manifest, col)
    if len(manifest) < n_splits:
        raise ConfigError(f"{n_splits} folds need at least {n_splits} recordings, found {len(manifest)}")
    rng = np.random.default_rng(seed)
    rows = manifest.iloc[rng.permutation(len(manifest))]
    sizes = np.zeros(n_splits)
    counts = {col: {} for col in balance_cols}
    assign: dict[str, int] = {}
    for _, row in rows.iterrows():
        cost = sizes * (len(balance_cols) * len(manifest) + 1)
        for col in balance_cols:
            cost = cost + counts[col].setdefault(str(row[col]), np.zeros(n_splits))
        best = np.flatnonzero(cost == cost.min())
        k = int(best[rng.integers(len(best))])
        assign[row["recording_id"]] = k
        sizes[k] += 1
        for col in balance_cols:
            counts[col][str(row[col])][k] += 1
    # then swaps between folds (sizes stay equal) while they lower the imbalance of every column
    ids = list(assign)
    values = {col: manifest.set_index("recording_id").loc[ids, col].astype(str).to_dict() for col in balance_cols}

    def imbalance(col: str, value: str) -> float:
        # n_splits^2 x the squared deviations from the mean: integers, so exact in floating point
        # and independent of the order of summation (a set's order changes with PYTHONHASHSEED)
        c = counts[col][value]
        return float(((c * n_splits - c.sum()) ** 2).sum())

    for _ in range(50 * len(ids)):
        a, b = ids[rng.integers(len(ids))], ids[rng.integers(len(ids))]
        ka, kb = assign[a], assign[b]
        if ka == kb:
            continue
        touched = sorted({(col, values[col][a]) for col in balance_cols} | {(col, values[col][b]) for col in balance_cols})
        before = sum(imbalance(c, v) for c, v in touched)
        for col in balance_cols:
            counts[col][values[col][a]][[ka, kb]] += [-1, 1]
            counts[col][values[col][b]][[kb, ka]] += [-1, 1]
        if sum(imbalance(c, v) for c, v in touched) < before:
            assign[a], assign[b] = kb, ka
        else:  # undo
            for col in balance_cols:
                counts[col][values[col][a]][[ka, kb]] -= [-1, 1]
                counts[col][values[col][b]][[kb, ka]] -= [-1, 1]
    folds = []
    for k in range(n_splits):
        test = sorted(r for r, f in assign.items() if f == k)
        rest = sorted(r for r, f in assign.items() if f != k)
        train, val = _split_validation(manifest, rest, "recording_id", val_fraction, seed + k)
        folds.append(Fold(f"fold{k}", tuple(train), tuple(val), tuple(test)))
    return folds


@PROTOCOLS.register("leave_one_group_out")
def leave_one_group_out(
    manifest: pd.DataFrame, group_col: str, val_fraction: float = 0.0, seed: int = 0, val_group_col: str = "recording_id",
    link_col: str | None = None, val_stratify_col: str | None = None,
) -> list[Fold]:
    """One fold per value of ``group_col`` (e.g. tissue): every recording of that value is tested,
    none of it is in training or validation; validation holds out ``val_fraction`` of the training
    ``val_group_col`` groups; recordings sharing a ``link_col`` value with a test recording are left
    out of training and validation."""
    _require(manifest, group_col)
    groups = sorted(manifest[group_col].astype(str).unique())
    if len(groups) < 2:
        raise ConfigError(f"leave-one-out over '{group_col}' needs at least 2 groups, found {groups}")
    folds = []
    for k, g in enumerate(groups):
        is_g = manifest[group_col].astype(str) == g
        train, val = _split_validation(manifest, list(manifest.loc[~is_g, "recording_id"]), val_group_col, val_fraction, seed + k,
                                       val_stratify_col)
        folds.append(_unlink_from_test(manifest, Fold(f"out_{g}", tuple(train), tuple(val), tuple(sorted(manifest.loc[is_g, "recording_id"]))), link_col))
    return folds


@PROTOCOLS.register("variants")
def variants(manifest: pd.DataFrame, base: dict[str, Any], variants: dict[str, dict[str, Any]], seed: int = 0) -> list[Fold]:
    """Another protocol run once per variant (an ablation, architectures of one table): each
    variant has config ``overrides`` (Hydra dotlist) and may replace the ``protocol``. Folds are
    named ``<variant>/<fold>``; with the same protocol every variant sees the same folds."""
    if not variants:
        raise ConfigError("the variants protocol needs at least one variant")
    folds = []
    for name, v in variants.items():
        if "/" in name:
            raise ConfigError(f"variant name '{name}' must not contain '/'")
        v = dict(v or {})
        inner = v.get("protocol") or base
        if inner.get("name") == "variants":
            raise ConfigError("variants cannot nest")
        for f in build_folds(manifest, inner, seed):
            folds.append(Fold(f"{name}/{f.name}", f.train, f.val, f.test, variant=name, overrides=tuple(v.get("overrides") or ())))
    return folds


def protocol_settings(name: str) -> list[str]:
    """The settings (config keys) the protocol ``name`` takes, besides ``name`` and ``train_fraction``."""
    params = inspect.signature(PROTOCOLS.get(name)).parameters
    return [k for k in params if k not in ("manifest", "seed")]


def check_protocol_settings(name: str, settings: dict[str, Any]) -> None:
    """Refuse a setting the protocol does not take (a typo in a protocol YAML or override would
    otherwise change nothing, silently), naming the valid ones."""
    valid = protocol_settings(name)
    unknown = sorted(set(settings) - set(valid) - {"seed"})
    if unknown:
        raise ConfigError(f"protocol '{name}' has no setting {', '.join(repr(k) for k in unknown)}; its settings: "
                          f"{', '.join(valid)} (and train_fraction)")
    required = [k for k, p in inspect.signature(PROTOCOLS.get(name)).parameters.items()
                if p.default is inspect.Parameter.empty and k not in ("manifest", "seed")]
    missing = [k for k in required if k not in settings]
    if missing:
        raise ConfigError(f"protocol '{name}' needs the setting(s) {', '.join(missing)} (protocol.{missing[0]}=...)")


def build_folds(manifest: pd.DataFrame, protocol_cfg: dict[str, Any], seed: int) -> list[Fold]:
    """Folds of the protocol named in ``protocol_cfg['name']``; with ``train_fraction`` < 1 (a
    data-scaling study) each fold keeps that share of its training recordings (``subsample_training``)."""
    cfg = dict(protocol_cfg)
    name = cfg.pop("name")
    fraction = float(cfg.pop("train_fraction", 1.0) or 1.0)
    check_protocol_settings(name, cfg)
    folds = PROTOCOLS.build(name, manifest=manifest, seed=seed, **cfg)
    folds = [subsample_training(f, fraction, seed) for f in folds] if fraction < 1.0 else folds
    refuse_split_sources(manifest, folds)
    return folds


SOURCE_COL = "source_recording"   # the recording an imported segment was cut from (an importer's segment_s)


def refuse_split_sources(manifest: pd.DataFrame, folds: list[Fold]) -> None:
    """Segments cut from one recording (manifest ``source_recording``) share its trial: none may sit in
    a fold's test split while another trains or validates, nor in its validation split while another
    trains. Refused with the fold, the recordings and the settings that keep them together."""
    if SOURCE_COL not in manifest.columns:
        return
    cut = manifest[manifest[SOURCE_COL].notna() & (manifest[SOURCE_COL].astype(str) != "")]
    src = dict(zip(cut["recording_id"].astype(str), cut[SOURCE_COL].astype(str), strict=True))
    if not src:
        return
    for f in folds:
        sets = {k: {src[r] for r in getattr(f, k) if r in src} for k in ("train", "val", "test")}
        for held, others in (("test", ("train", "val")), ("val", ("train",))):
            both = sorted(sets[held] & set().union(*(sets[o] for o in others)))
            if both:
                raise ConfigError(f"fold {f.name}: segments of recording(s) {both[:3]} are in its {held} split and in its "
                                 f"{' / '.join(others)} split (one trial on both sides): keep them together with "
                                 f"protocol.group_col={SOURCE_COL} (and protocol.val_group_col={SOURCE_COL})")


def subsample_training(fold: Fold, fraction: float, seed: int) -> Fold:
    """``fold`` with ``ceil(fraction x n)`` of its n training recordings (at least one), the same
    validation and test recordings. The recordings kept are a prefix of one permutation per fold
    (seeded by the seed and the fold's name without its variant), so the subsets are nested (25 %
    inside 50 % inside 100 %) and every variant of a table gets the same subset."""
    if not 0.0 < fraction <= 1.0:
        raise ConfigError(f"protocol train_fraction must be in (0, 1], got {fraction}")
    order = np.random.default_rng(named_seed(seed, "train_fraction/" + fold.name.rpartition("/")[2])).permutation(len(fold.train))
    n = max(1, int(np.ceil(fraction * len(fold.train))))
    keep = tuple(sorted(fold.train[i] for i in order[:n]))
    return Fold(fold.name, keep, fold.val, fold.test, variant=fold.variant, overrides=fold.overrides)


def _as_set(values: list[Any] | None) -> set[str]:
    return {str(v) for v in values or []}


@PROTOCOLS.register("group_sets")
def group_sets(manifest: pd.DataFrame, group_col: str, train_groups: list[Any], test_groups: list[Any] | None = None,
              val_groups: list[Any] | None = None, val_fraction: float = 0.2, val_group_col: str = "recording_id", seed: int = 0,
              link_col: str | None = None) -> list[Fold]:
    """One fold ``holdout``: training on the recordings whose ``group_col`` (e.g. a camera view) is in
    ``train_groups`` minus ``val_groups``, validation on ``val_groups`` (a subset of the training
    groups) or, when null, on ``val_fraction`` of the training ``val_group_col`` groups, test on
    ``test_groups`` (null: every group not in training). Recordings of groups in none of the sets
    are left out (logged), and so are training / validation recordings that share a ``link_col``
    value with a test recording."""
    _require(manifest, group_col)
    groups = manifest[group_col].astype(str)
    present = sorted(groups.unique())
    train, val = _as_set(train_groups), _as_set(val_groups)
    test = _as_set(test_groups) if test_groups is not None else set(present) - train
    for name, wanted in (("train_groups", train), ("val_groups", val), ("test_groups", test)):
        missing = sorted(wanted - set(present))
        if missing:
            raise ConfigError(f"protocol group_sets: {name} {missing} have no recording ({group_col} values: {present})")
    if not train:
        raise ConfigError("protocol group_sets: train_groups is empty")
    if not test:
        raise ConfigError(f"protocol group_sets: no test group (every {group_col} is in train_groups {sorted(train)})")
    if train & test:
        raise ConfigError(f"protocol group_sets: {sorted(train & test)} are in both train_groups and test_groups")
    if not val <= train:
        raise ConfigError(f"protocol group_sets: val_groups {sorted(val - train)} are not training groups (validation is carved "
                         f"from train_groups {sorted(train)}, never from a test group)")
    if val and val == train:
        raise ConfigError(f"protocol group_sets: val_groups {sorted(val)} take every training group; nothing left to train on")
    unused = sorted(set(present) - train - test)
    if unused:
        log.info("protocol group_sets: recordings of %s %s are in no set and left out", group_col, unused)
    in_train, in_test = groups.isin(train), groups.isin(test)
    if val:
        in_val = groups.isin(val)
        train_ids = sorted(manifest.loc[in_train & ~in_val, "recording_id"])
        val_ids = sorted(manifest.loc[in_val, "recording_id"])
    else:
        train_ids, val_ids = _split_validation(manifest, list(manifest.loc[in_train, "recording_id"]), val_group_col, val_fraction, seed)
    return [_unlink_from_test(manifest, Fold("holdout", tuple(train_ids), tuple(val_ids), tuple(sorted(manifest.loc[in_test, "recording_id"]))), link_col)]


def _require(manifest: pd.DataFrame, col: str) -> None:
    if col not in manifest.columns:
        raise UnknownNameError(f"manifest has no column '{col}'; columns: {list(manifest.columns)}")
