"""Lightning DataModule of one palpation fold: one item per recording (the whole sequence at the
common rate), inputs as the model variant asks (video features, IMU, kinematics, Young's modulus)."""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader

from core.errors import ConfigError, DataValidationError, UnknownNameError
from datasets.palpation.sequences import FeatureCache, Sequence, SequenceSpec, load_sequence, report_resampling
from datasets.store.reader import RecordingStore

INPUTS = ("video", "imu", "kinematics", "modulus")


@dataclass(frozen=True)
class InputSpec:
    """Which inputs the model uses: any non-empty subset of video / IMU / kinematics / modulus (an
    ablation variant switches one off); ``grey``: side of the down-sampled grey frames a pixel
    baseline reads (0: none)."""

    video: bool = True
    imu: bool = True
    modulus: bool = True
    grey: int = 0
    kinematics: bool = False

    @property
    def used(self) -> tuple[str, ...]:
        return tuple(n for n in INPUTS if getattr(self, n))


FLAGS = ("video", "imu", "modulus", "kinematics", "grey")


def input_spec(video: bool = True, imu: bool = True, modulus: bool = True, grey: int = 0, kinematics: bool = False) -> InputSpec:
    """The ``model.inputs`` flags as an ``InputSpec``."""
    return InputSpec(bool(video), bool(imu), bool(modulus), int(grey or 0), bool(kinematics))


def inputs_from_config(node: Any = None) -> InputSpec:
    """``model.inputs``, the node of flags {video, imu, modulus, kinematics, grey} (its one form:
    ``model.inputs.kinematics=true model.inputs.imu=false``; an ablation's variants switch flags the
    same way, so they compose with it), as an ``InputSpec``; None: the default (video, IMU, modulus)."""
    if node is None:
        return input_spec()
    if not isinstance(node, Mapping):
        raise ConfigError(f"model.inputs is a node of flags ({', '.join(FLAGS)}), got {list(node) if not isinstance(node, str) else node!r}: "
                          "switch each input with its flag, e.g. model.inputs.kinematics=true model.inputs.video=false")
    unknown = sorted(set(node) - set(FLAGS))
    if unknown:
        raise UnknownNameError(f"model.inputs: unknown flag(s) {unknown}; flags: {', '.join(FLAGS)} (e.g. model.inputs.kinematics=true)")
    return input_spec(**dict(node))


def check_kinematics_columns(store: RecordingStore, rec_ids: list[str]) -> None:
    """Refuse recordings whose kinematics columns (the manifest's ``kinematics_columns``: names in
    channel order) differ in names or order: one encoder input means one meaning per channel."""
    man = store.manifest.set_index("recording_id")
    if "kinematics_columns" not in man.columns:
        return
    named = [(rid, str(man.loc[rid, "kinematics_columns"]).split()) for rid in rec_ids
             if isinstance(man.loc[rid, "kinematics_columns"], str) and man.loc[rid, "kinematics_columns"]]
    for rid, names in named[1:]:
        first, ref = named[0]
        if names != ref:
            how = "in another order" if sorted(names) == sorted(ref) else "other columns"
            raise DataValidationError(str(store.path), f"kinematics columns {names} differ from those of recording '{first}' {ref} ({how}): "
                                      "import the recordings into one store with one importer.settings.kinematics_columns.channels "
                                      "(the importer reorders the same columns)", rid, "kinematics_columns")


class MissingInputError(DataValidationError):
    """A model variant needs an input the store's recordings lack. ``override`` is the Hydra override
    that leaves the input out; a fold loop may record the variant as skipped instead of aborting."""

    def __init__(self, file: str, message: str, recording: str, field: str, override: str) -> None:
        super().__init__(file, message, recording, field)
        self.override = override


def missing_input(store: RecordingStore, rec_ids: list[str], inputs: InputSpec) -> MissingInputError | None:
    """The first input ``inputs`` asks for that a recording of ``rec_ids`` lacks, as an error naming
    the override to use; None when every recording has what the variant needs."""
    man = store.manifest.set_index("recording_id")
    wants = ((inputs.video or inputs.grey > 0, "has_video", "video", "model.inputs.video=false"),
             (inputs.imu, "has_imu", "IMU", "model.inputs.imu=false"),
             (inputs.kinematics, "has_kinematics", "kinematics", "model.inputs.kinematics=false"))
    for rid in rec_ids:
        row = man.loc[rid]
        for flag, column, what, override in wants:
            if flag and not _flag(row.get(column, False)):
                return MissingInputError(str(store.path), f"the model needs {what} but this recording has none: leave it out with "
                                                          f"{override} (each input has its flag: model.inputs.<input>=true|false)",
                                             rid, column, override)
        if inputs.modulus and not np.isfinite(float(row.get("youngs_modulus_kpa", np.nan))):
            return MissingInputError(str(store.path), "the model needs the Young's modulus but it was not measured: leave it out with "
                                                      "model.inputs.modulus=false", rid, "youngs_modulus_kpa", "model.inputs.modulus=false")
    return None


def _flag(v) -> bool:
    """A manifest boolean (True / 'True' / 1; NaN or absent: False)."""
    if isinstance(v, str):
        return v.strip().lower() in ("true", "1", "yes")
    try:
        return bool(v) and v == v
    except (TypeError, ValueError):
        return False


def grey_thumbnails(frames: np.ndarray, size: int) -> np.ndarray:
    """(T, 3, H, W) uint8 -> (T, size * size) float32 in [0, 1]: the channel mean, area-averaged
    to ``size`` x ``size`` pixels."""
    x = torch.from_numpy(np.ascontiguousarray(frames)).float().mean(1, keepdim=True) / 255.0
    return torch.nn.functional.adaptive_avg_pool2d(x, size).flatten(1).numpy()


VIDEO_NORMS = ("train", "recording")


@lru_cache(maxsize=8)
def _store(path: str, mtime_ns: int) -> RecordingStore:
    from datasets.store.reader import open_store

    return open_store(path, validate=False)


@lru_cache(maxsize=4096)
def _cached_sequence(path: str, mtime_ns: int, rec_id: str, spec: SequenceSpec, with_frames: bool) -> Sequence:
    """Resampled sequences are kept per process: folds and variants of one run share them."""
    return load_sequence(_store(path, mtime_ns), rec_id, spec, with_frames)


def collate(items: list[dict]) -> dict[str, torch.Tensor]:
    """Pad sequences of different lengths (any trailing shape and dtype); ``mask`` marks the valid
    steps. An input the variant does not use is a (B, T, 1) zero placeholder."""
    T = max(len(it["y"]) for it in items)
    out: dict[str, torch.Tensor] = {}
    for key in ("video", "imu", "kinematics", "frames", "y"):
        first = items[0].get(key)
        if first is None:
            if key != "frames":
                out[key] = torch.zeros(len(items), T, 1)
            continue
        arr = np.zeros((len(items), T, *first.shape[1:]), dtype=first.dtype)
        for i, it in enumerate(items):
            arr[i, : len(it[key])] = it[key]
        out[key] = torch.from_numpy(arr)
    mask = np.zeros((len(items), T), dtype=bool)
    for i, it in enumerate(items):
        mask[i, : len(it["y"])] = True
    out["mask"] = torch.from_numpy(mask)
    out["modulus"] = torch.tensor([it["modulus"] for it in items], dtype=torch.float32)
    out["rec"] = torch.tensor([it["rec"] for it in items], dtype=torch.long)
    return out


class PalpationDataModule(L.LightningDataModule):
    """Items per recording: ``video`` cached backbone features (T, D) (centred per recording with
    ``video_norm='recording'``), ``imu`` (T, 18), ``kinematics`` (T, K), ``modulus`` kPa, ``y`` (T, n_out) N, ``grey``
    (T, g * g) down-sampled grey frames when ``inputs.grey`` = g > 0 (for a pixel baseline) and, with
    ``finetune``, the resampled ``frames`` (T, 3, H, W) uint8 for the trainable encoder. ``stats``:
    mean / SD of each input over the training recordings (the features of the initial weights)."""

    def __init__(self, store: RecordingStore, train_ids: list[str], val_ids: list[str], test_ids: list[str], spec: SequenceSpec,
                 inputs: InputSpec, backbone: str, weights: str, input_size: int, cache_dir: str, batch_size: int = 8,
                 progress: bool = True, video_norm: str = "train", finetune: bool = False, feature_workers: int = 1) -> None:
        super().__init__()
        if video_norm not in VIDEO_NORMS:
            raise UnknownNameError(f"unknown video_norm '{video_norm}'; valid: {', '.join(VIDEO_NORMS)}")
        self.video_norm, self.finetune = video_norm, bool(finetune) and inputs.video
        self.store, self.spec, self.inputs = store, spec, inputs
        self.ids = {"train": list(train_ids), "val": list(val_ids), "test": list(test_ids)}
        self.backbone, self.weights, self.input_size, self.cache_dir = backbone, weights, input_size, cache_dir
        self.batch_size, self.progress = batch_size, progress
        self.feature_workers = int(feature_workers)   # processes that encode missing features (FeatureCache.fill)
        self.items: dict[str, dict] = {}
        self.stats: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.video_dim = self.imu_dim = self.kin_dim = 0  # feature widths, known after setup
        self.cache: FeatureCache | None = None

    @property
    def all_ids(self) -> list[str]:
        return [r for split in ("train", "val", "test") for r in self.ids[split]]

    def _check_inputs(self) -> None:
        err = missing_input(self.store, self.all_ids, self.inputs)
        if err is not None:
            raise err

    def setup(self, stage: str | None = None) -> None:
        if self.items:
            return
        self._check_inputs()
        mtime = os.stat(self.store.path).st_mtime_ns
        if self.inputs.video:
            self.cache = FeatureCache(self.cache_dir, self.backbone, self.weights, self.input_size, self.store, self.spec.rate_hz)
        seqs = {}
        for rid in self.all_ids:
            need_frames = (self.inputs.video and (self.finetune or not self.cache.path(rid).exists())) or self.inputs.grey > 0
            seqs[rid] = _cached_sequence(str(self.store.path), mtime, rid, self.spec, need_frames)
        report_resampling(list(seqs.values()), self.spec.rate_hz, str(self.store.path))
        feats = self.cache.fill(list(seqs.values()), self.progress, self.feature_workers) if self.cache else {}
        if self.video_norm == "recording":
            # each recording's features less their mean over the recording: what is static in the
            # scene (the tissue's colour and texture, the lighting) is removed, what moves remains
            feats = {rid: f - f.mean(0, keepdims=True) for rid, f in feats.items()}
        train_ids = self.ids["train"] or self.ids["test"]
        if feats:
            self.video_dim = int(next(iter(feats.values())).shape[1])
            v = np.concatenate([feats[r] for r in train_ids])
            self.stats["video"] = (v.mean(0), np.maximum(v.std(0), 1e-6))
        for i, rid in enumerate(self.all_ids):
            s = seqs[rid]
            self.items[rid] = {"video": None if self.finetune else feats.get(rid), "frames": s.frames if self.finetune else None,
                               "imu": s.imu if self.inputs.imu else None, "modulus": s.youngs_modulus, "y": s.targets, "rec": i,
                               "kinematics": s.kinematics if self.inputs.kinematics else None,
                               "grey": grey_thumbnails(s.frames, self.inputs.grey) if self.inputs.grey > 0 else None}
        train = [self.items[r] for r in train_ids]
        if self.inputs.imu:
            m = np.concatenate([it["imu"] for it in train])
            self.imu_dim = int(m.shape[1])
            self.stats["imu"] = (m.mean(0), np.maximum(m.std(0), 1e-6))
        if self.inputs.kinematics:
            check_kinematics_columns(self.store, self.all_ids)
            widths = {rid: self.items[rid]["kinematics"].shape[1] for rid in self.all_ids}
            if len(set(widths.values())) > 1:
                raise DataValidationError(str(self.store.path), f"recordings log different numbers of kinematics channels {sorted(set(widths.values()))} "
                                                                "(import them with the same importer.settings.kinematics_columns.channels)",
                                          min(widths, key=widths.get), "kinematics")
            k = np.concatenate([it["kinematics"] for it in train])
            self.kin_dim = int(k.shape[1])
            self.stats["kinematics"] = (k.mean(0), np.maximum(k.std(0), 1e-6))
        y = np.concatenate([it["y"] for it in train])
        self.stats["target"] = (y.mean(0), np.maximum(y.std(0), 1e-6))   # per output axis, N (the module standardises its targets)
        ym = np.array([it["modulus"] for it in train], dtype=float)
        if self.inputs.modulus:
            self.stats["modulus"] = (np.array([ym.mean()]), np.array([max(ym.std(), 1e-6)]))

    def rec_ids(self, split: str) -> list[str]:
        return self.ids[split]

    def target_stats(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and SD (n_out,) N of the force targets over the training recordings."""
        return self.stats["target"]

    def _dl(self, split: str, shuffle: bool) -> DataLoader:
        items = [self.items[r] for r in self.ids[split]]
        return DataLoader(items, batch_size=self.batch_size, shuffle=shuffle, collate_fn=collate)

    def train_dataloader(self) -> DataLoader:
        return self._dl("train", True)

    def val_dataloader(self) -> DataLoader:
        return self._dl("val", False)

    def predict_dataloader(self) -> DataLoader:
        return self._dl("test", False)
