"""Fold data of the endovascular family: the action network's images and the force-mode
recogniser's force windows, from the demonstrations of one fold (a leave-one-phantom-out split).

- Training data choice: ``train_cases`` keeps the training / validation demonstrations of those
  cases ("I(a)", ...) or case groups ("I" = I(a) and I(b)); the paper's "case I data", "case II data",
  "multi-data" (I + II). Test recordings (the held-out phantoms) are all kept.
- Images: ``frames`` (N, H, W) uint8, the preprocessed image before each action, resized to
  ``input_hw`` (cv2 INTER_AREA) and scaled to [0, 1]; label ``action`` (N,). The training images are
  augmented ``augment.copies`` times (``datasets.endovascular.augment``) *after* the split: only the
  fold's training recordings enter the pool; validation and test images are never augmented.
- Force windows: the last ``window`` (M = 50) values of ``force`` at 90 Hz ending at the current
  sample (the current value is the window's last column, which the network also feeds to FC1),
  label ``force_mode`` at that sample; a window every ``train_step`` samples in training and every
  ``eval_step`` in validation / test; the first M - 1 samples of a recording have no full window.

Batches: ``image`` (B, 1, h, w) float, ``y`` (B,), ``rec`` (B,) index into ``all_ids``, ``step`` (B,)
the decision index; force: ``window`` (B, M) N, ``y`` (B,), ``rec``, ``step`` (the 90 Hz sample).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import cv2
import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, RandomSampler, WeightedRandomSampler

from core.errors import ConfigError, DataValidationError
from datasets.endovascular.augment import AugmentSpec, pool_item
from datasets.store.reader import RecordingStore
from datasets.windows import WindowSet, WindowSpec, identity_collate, window_ends

log = logging.getLogger(__name__)

N_FORCE_MODES = 2  # 0 normal, 1 abnormal


ACTION_CLASS_WEIGHTS = ("none", "balanced", "sqrt")


def case_group(case: str) -> str:
    """'II(c)' -> 'II' (the paper's "case II data")."""
    return str(case).split("(")[0].strip()


def select_cases(manifest, ids: list[str], cases: list[str] | None) -> list[str]:
    """The recordings of ``ids`` whose manifest ``case`` is in ``cases`` (names or groups); all when None."""
    if not cases:
        return list(ids)
    wanted = {str(c) for c in cases}
    case_of = manifest.set_index("recording_id")["case"].astype(str)
    return [r for r in ids if case_of[r] in wanted or case_group(case_of[r]) in wanted]


@dataclass(frozen=True)
class ForceWindowSpec:
    """Force windows: ``window`` values (M) ending at the current 90 Hz sample, one every ``*_step`` samples."""

    window: int = 50
    train_step: int = 3
    eval_step: int = 1

    def __post_init__(self) -> None:
        if int(self.window) < 2 or int(self.train_step) < 1 or int(self.eval_step) < 1:
            raise ConfigError(f"force windows need window >= 2 and steps >= 1, got {self}")


@dataclass
class Demonstration:
    """One recording in memory: images (N, h, w) uint8, actions (N,), force (K,) N, modes (K,)."""

    rid: str
    images: np.ndarray
    actions: np.ndarray
    force: np.ndarray
    force_mode: np.ndarray
    meta: dict = field(default_factory=dict)


def resize_frames(frames: np.ndarray, hw: tuple[int, int]) -> np.ndarray:
    """(N, H, W) uint8 -> (N, h, w) uint8 (area interpolation); unchanged at the same size."""
    if frames.shape[1:3] == tuple(hw):
        return np.ascontiguousarray(frames)
    return np.stack([cv2.resize(f, (hw[1], hw[0]), interpolation=cv2.INTER_AREA) for f in frames]) if len(frames) else \
        np.zeros((0, *hw), np.uint8)


def load_demonstration(store: RecordingStore, rid: str, hw: tuple[int, int], n_actions: int) -> Demonstration:
    """Read and check one recording (labels in range, frames and actions of one length)."""
    frames = store.read(rid, "frames")
    actions = store.read(rid, "action").astype(np.int64)
    force = store.read(rid, "force").astype(np.float32)
    mode = store.read(rid, "force_mode").astype(np.int64)
    path = str(store.path)
    if frames.ndim != 3:
        raise DataValidationError(path, f"frames must be (N, H, W) grey images, got shape {frames.shape}", rid, "frames")
    if len(frames) != len(actions):
        raise DataValidationError(path, f"{len(frames)} frames but {len(actions)} action labels", rid, "action")
    if len(actions) and (actions.min() < 0 or actions.max() >= n_actions):
        raise DataValidationError(path, f"action labels outside 0..{n_actions - 1}", rid, "action")
    if len(force) != len(mode):
        raise DataValidationError(path, f"{len(force)} force samples but {len(mode)} force-mode labels", rid, "force_mode")
    if len(mode) and not np.isin(mode, (0, 1)).all():
        raise DataValidationError(path, "force_mode labels must be 0 (normal) or 1 (abnormal)", rid, "force_mode")
    return Demonstration(rid, resize_frames(frames, hw), actions, force, mode)


class _Images(Dataset):
    """Images of one split; the training split is the augmented pool (``factor`` items per image)."""

    def __init__(self, demos: list[Demonstration], rec_index: dict[str, int], augment: AugmentSpec | None, seed: int) -> None:
        self.images = np.concatenate([d.images for d in demos]) if demos else np.zeros((0, 1, 1), np.uint8)
        self.labels = np.concatenate([d.actions for d in demos]) if demos else np.zeros(0, np.int64)
        self.rec = np.concatenate([np.full(len(d.actions), rec_index[d.rid]) for d in demos]).astype(np.int64) if demos else np.zeros(0, np.int64)
        self.step = np.concatenate([np.arange(len(d.actions)) for d in demos]).astype(np.int64) if demos else np.zeros(0, np.int64)
        self.augment, self.seed = augment, int(seed)
        self.factor = augment.factor if augment is not None else 1

    def __len__(self) -> int:
        return len(self.labels) * self.factor

    def item(self, i: int) -> tuple[np.ndarray, int]:
        """(image (h, w) uint8, source index) of item ``i``."""
        if self.augment is None:
            return self.images[i], int(i)
        return pool_item(self.images, i, self.augment, self.seed)

    def __getitems__(self, indices) -> dict[str, torch.Tensor]:
        items = [self.item(int(i)) for i in indices]
        src = np.array([s for _, s in items], dtype=np.int64)
        img = np.stack([im for im, _ in items]).astype(np.float32) / 255.0
        return {"image": torch.from_numpy(img).unsqueeze(1), "y": torch.from_numpy(self.labels[src]),
                "rec": torch.from_numpy(self.rec[src]), "step": torch.from_numpy(self.step[src])}

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return {k: v[0] for k, v in self.__getitems__([i]).items()}


class _ForceWindows(Dataset):
    """``datasets.windows.WindowSet`` over one split's force, renamed to the force network's batch keys."""

    def __init__(self, demos: list[Demonstration], rec_index: dict[str, int], spec: ForceWindowSpec, step: int) -> None:
        by_id = {d.rid: d for d in demos}
        wspec = WindowSpec(int(spec.window))

        def load(rid: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            d = by_id[rid]
            return d.force[:, None], d.force_mode.astype(np.float32), window_ends(len(d.force), wspec, 0, int(step))

        self.ids = [d.rid for d in demos]
        self.windows = WindowSet(self.ids, load, wspec) if demos else None  # an empty split (no validation recordings) has none
        self.rec_map = np.array([rec_index[r] for r in self.ids], dtype=np.int64)

    def __len__(self) -> int:
        return len(self.windows) if self.windows is not None else 0

    @property
    def labels(self) -> np.ndarray:
        if self.windows is None:
            return np.zeros(0, np.int64)
        idx = self.windows.index
        return self.windows.targets[self.windows.base[idx[:, 0]] + idx[:, 1]].astype(np.int64) if len(idx) else np.zeros(0, np.int64)

    def __getitems__(self, indices) -> dict[str, torch.Tensor]:
        b = self.windows.__getitems__(indices)
        return {"window": b["x"][..., 0], "y": b["y"].long(), "rec": torch.from_numpy(self.rec_map[b["rec"].numpy()]), "step": b["t"]}

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        return {k: v[0] for k, v in self.__getitems__([i]).items()}


class EndovascularDataModule(L.LightningDataModule):
    """Both tasks of one fold; ``action`` and ``force`` are the per-stage datamodules."""

    def __init__(self, store: RecordingStore, train_ids: list[str], val_ids: list[str], test_ids: list[str], input_hw=(64, 64),
                 augment: AugmentSpec | None = None, force: ForceWindowSpec | None = None, train_cases: list[str] | None = None,
                 batch_size: int = 32, eval_batch_size: int = 256, samples_per_epoch: int = 0, force_batch_size: int = 256,
                 force_windows_per_epoch: int = 0, n_actions: int = 5, seed: int = 0, force_balanced_sampling: bool = False,
                 action_successful_only: bool = True) -> None:
        super().__init__()
        self.store = store
        man = store.manifest
        self.train_cases = list(train_cases) if train_cases else None
        self.ids = {"train": select_cases(man, sorted(train_ids), self.train_cases), "val": select_cases(man, sorted(val_ids), self.train_cases),
                    "test": sorted(test_ids)}
        if not self.ids["train"] and self.ids["val"]:
            # a case with too few demonstrations for the protocol's validation share (a smoke store): train on them, validate on none
            log.warning("cases %s: every training demonstration of the fold was held out for validation; training on them, no validation",
                        self.train_cases)
            self.ids["train"], self.ids["val"] = self.ids["val"], []
        if not self.ids["train"] and (train_ids or not test_ids):
            raise ConfigError(f"no training demonstration of cases {self.train_cases} in this fold "
                             f"(cases present: {sorted(man[man.recording_id.isin(train_ids)]['case'].astype(str).unique())})")
        # the action network imitates the demonstrations that reached their target; a failed one's force events stay
        # with the force-mode recogniser (its labels are physics events, true whatever the outcome)
        self.action_ids = {k: list(v) for k, v in self.ids.items()}
        if action_successful_only and "success" in man.columns:
            ok = set(man.loc[man["success"].astype(str).str.lower().isin(("true", "1")), "recording_id"])
            for split in ("train", "val"):
                kept = [r for r in self.ids[split] if r in ok]
                if len(kept) < len(self.ids[split]):
                    log.info("action network: %d failed %s demonstration(s) left out", len(self.ids[split]) - len(kept), split)
                self.action_ids[split] = kept or self.ids[split]
        self.input_hw = tuple(int(v) for v in input_hw)
        self.augment = augment or AugmentSpec()
        self.force_spec = force or ForceWindowSpec()
        self.batch_size, self.eval_batch_size, self.samples_per_epoch = int(batch_size), int(eval_batch_size), int(samples_per_epoch)
        self.force_batch_size, self.force_windows_per_epoch = int(force_batch_size), int(force_windows_per_epoch)
        self.force_balanced_sampling = bool(force_balanced_sampling)   # draw normal and abnormal training windows equally often
        self.n_actions, self.seed = int(n_actions), int(seed)
        self.demos: dict[str, Demonstration] = {}
        self.images: dict[str, _Images] = {}
        self.windows: dict[str, _ForceWindows] = {}
        self.action = ActionData(self)
        self.force = ForceData(self)

    @property
    def all_ids(self) -> list[str]:
        return [r for split in ("train", "val", "test") for r in self.ids[split]]

    def setup(self, stage: str | None = None) -> None:
        if self.images:
            return
        index = {rid: i for i, rid in enumerate(self.all_ids)}
        for rid in dict.fromkeys(self.all_ids):
            self.demos[rid] = load_demonstration(self.store, rid, self.input_hw, self.n_actions)
        for split, ids in self.ids.items():
            demos = [self.demos[r] for r in ids]
            # augmentation after the split: the training pool is built from this fold's training recordings only
            self.images[split] = _Images([self.demos[r] for r in self.action_ids[split]], index,
                                         self.augment if split == "train" and self.augment.enabled else None, self.seed)
            step = self.force_spec.train_step if split == "train" else self.force_spec.eval_step
            self.windows[split] = _ForceWindows(demos, index, self.force_spec, step)

    # -- statistics fitted on the training split only --------------------------------------------
    def force_stats(self) -> tuple[float, float]:
        """Mean and SD (N) of the training recordings' force samples."""
        f = np.concatenate([self.demos[r].force for r in self.ids["train"]]) if self.ids["train"] else np.zeros(1)
        return float(f.mean()), float(max(f.std(), 1e-6))

    def force_class_weight(self) -> list[float]:
        """Balanced class weights (n / (2 n_c)) of the training windows' force modes; 1 for an absent class."""
        y = self.windows["train"].labels
        counts = np.bincount(y, minlength=N_FORCE_MODES).astype(float)
        return [float(len(y) / (N_FORCE_MODES * c)) if c else 1.0 for c in counts]

    def action_class_weight(self, kind: str = "balanced") -> list[float]:
        """Class weights of the training images' actions: ``balanced`` n / (K n_c), ``sqrt`` its square
        root (a milder weighting of the rare combined actions), ``none`` all 1; 1 for an absent class."""
        if kind not in ACTION_CLASS_WEIGHTS:
            raise ConfigError(f"model.action.class_weight: {kind!r} is not one of {list(ACTION_CLASS_WEIGHTS)}")
        y = self.images["train"].labels
        counts = np.bincount(y, minlength=self.n_actions).astype(float)
        w = np.array([len(y) / (self.n_actions * c) if c else 1.0 for c in counts])
        return [float(v) for v in {"balanced": w, "sqrt": np.sqrt(w), "none": np.ones_like(w)}[kind]]

    def action_majority(self) -> int:
        """The most frequent training action (the trivial baseline)."""
        return int(np.bincount(self.images["train"].labels, minlength=self.n_actions).argmax())


class _TaskData(L.LightningDataModule):
    """One task's loaders over the parent's splits; ``ids`` as the parent's (the fold loop reads it)."""

    def __init__(self, parent: EndovascularDataModule) -> None:
        super().__init__()
        self.parent = parent

    @property
    def ids(self) -> dict[str, list[str]]:
        return self.parent.ids

    def setup(self, stage: str | None = None) -> None:
        self.parent.setup(stage)

    def split(self, name: str) -> Dataset:
        raise NotImplementedError

    def _loader(self, name: str, train: bool, batch_size: int, per_epoch: int) -> DataLoader | list:
        self.setup()
        data = self.split(name)
        if len(data) == 0:
            return []
        if train:
            sampler = RandomSampler(range(len(data)), num_samples=per_epoch or len(data))
            return DataLoader(data, batch_size=batch_size, sampler=sampler, collate_fn=identity_collate)
        return DataLoader(data, batch_size=batch_size, shuffle=False, collate_fn=identity_collate)


class ActionData(_TaskData):
    """The action network's images (training pool augmented)."""

    def split(self, name: str) -> _Images:
        return self.parent.images[name]

    def train_dataloader(self):
        p = self.parent
        return self._loader("train", True, p.batch_size, p.samples_per_epoch)

    def val_dataloader(self):
        return self._loader("val", False, self.parent.eval_batch_size, 0)

    def predict_dataloader(self):
        return self._loader("test", False, self.parent.eval_batch_size, 0)


class AggregatedActionData(ActionData):
    """The action network's data with ``extra`` demonstrations (DAgger's expert-labelled learner
    states) joined to the training recordings: one training pool (augmented as the training images
    are), the parent's validation and test images unchanged. ``extra`` must come from the training
    phantoms only (the caller's check); their images are (N, h, w) uint8 at the parent's ``input_hw``."""

    def __init__(self, parent: EndovascularDataModule, extra: list[Demonstration]) -> None:
        super().__init__(parent)
        self.extra = list(extra)
        self._train: _Images | None = None

    def split(self, name: str) -> _Images:
        if name != "train":
            return self.parent.images[name]
        if self._train is None:
            p = self.parent
            p.setup()
            bad = [d.rid for d in self.extra if d.images.shape[1:] != p.input_hw or len(d.images) != len(d.actions)]
            if bad:
                raise ConfigError(f"aggregated demonstrations {bad[:3]} are not (N, {p.input_hw[0]}, {p.input_hw[1]}) images with one label each")
            base = [p.demos[r] for r in p.action_ids["train"]]
            index = {rid: i for i, rid in enumerate(p.all_ids)}
            index.update({d.rid: len(index) + k for k, d in enumerate(self.extra)})
            self._train = _Images(base + self.extra, index, p.augment if p.augment.enabled else None, p.seed)
        return self._train


class ForceData(_TaskData):
    """The force-mode recogniser's windows."""

    def split(self, name: str) -> _ForceWindows:
        return self.parent.windows[name]

    def train_dataloader(self):
        p = self.parent
        if not p.force_balanced_sampling:
            return self._loader("train", True, p.force_batch_size, p.force_windows_per_epoch)
        # abnormal windows are rare (a few dozen of ~24k in some folds): uniform draws of 4k windows an epoch
        # hold one or two, so the network never sees the mode it must recognise; each mode is drawn half the time
        self.setup()
        data = self.split("train")
        y = data.labels
        counts = np.bincount(y, minlength=N_FORCE_MODES).astype(float)
        weights = torch.as_tensor(1.0 / counts[y], dtype=torch.double)
        sampler = WeightedRandomSampler(weights, num_samples=p.force_windows_per_epoch or len(data), replacement=True)
        return DataLoader(data, batch_size=p.force_batch_size, sampler=sampler, collate_fn=identity_collate)

    def val_dataloader(self):
        return self._loader("val", False, self.parent.eval_batch_size, 0)

    def predict_dataloader(self):
        return self._loader("test", False, self.parent.eval_batch_size, 0)

    def train_windows(self):
        """Every training window once, in order (what the threshold baseline fits its level on)."""
        return self._loader("train", False, self.parent.eval_batch_size, 0)

    def arrays(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """(windows (n, M) N, labels (n,)) of split ``name`` (the threshold baseline fits on these)."""
        self.setup()
        d = self.split(name)
        if len(d) == 0:
            return np.zeros((0, self.parent.force_spec.window), np.float32), np.zeros(0, np.int64)
        b = d.__getitems__(np.arange(len(d)))
        return b["window"].numpy(), b["y"].numpy()
