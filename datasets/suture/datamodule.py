"""Fold data of the suture family.

``SutureDataModule`` (stage 1 and the image-only networks): every frame of the fold's sequences
(read from the store per batch, ``FrameCache``: bounded memory at any size) with its force, the
tool position normalised by the rig's fixed travel and the sequence's index; training frames are
augmented, and an epoch is ``frames_per_epoch`` frames drawn at random (all frames when 0).
``FeatureWindows`` (stage 2 and comparison network 1): the frozen encoder's pooled features of
every frame (computed once per split), joined with the tool position, as windows of ``window``
steps ending at each frame (the first steps of a sequence repeat its first frame), the target the
force at the window's last step; ``window=1`` is the frame alone; ``position_only`` (no encoder):
the windows hold the position inputs alone (the position-only LSTM baseline).

Both expose the duck-typed interface of the baselines: ``ids[split]``, ``arrays(split)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import lightning as L
import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, RandomSampler

from core.errors import ConfigError
from datasets.store.reader import RecordingStore
from datasets.suture.augment import AugmentSpec, preprocess
from datasets.suture.frame_cache import FrameCache


@dataclass(frozen=True)
class Rig:
    """The robot's fixed workspace: a position p (mm) becomes (p - origin) / travel."""

    origin_mm: tuple[float, float, float] = (360.0, -120.0, 60.0)
    travel_mm: float = 120.0

    def normalise(self, pos_mm: np.ndarray) -> np.ndarray:
        return ((np.asarray(pos_mm, dtype=np.float32) - np.asarray(self.origin_mm, dtype=np.float32)) / self.travel_mm).astype(np.float32)


@dataclass
class Sequence:
    """One sequence's per-frame signals (its frames stay in the store: ``FrameCache``)."""

    rid: str
    pos: np.ndarray      # (T, 3) normalised
    force: np.ndarray    # (T,) N
    time: np.ndarray     # (T,) s


class _Frames(Dataset):
    """The frames of one split as (recording, step) pairs with their force and position."""

    def __init__(self, seqs: list[Sequence], rec_index: dict[str, int]) -> None:
        self.force = np.concatenate([s.force for s in seqs]).astype(np.float32)
        self.pos = np.concatenate([s.pos for s in seqs]).astype(np.float32)
        self.rec = np.concatenate([np.full(len(s.force), rec_index[s.rid]) for s in seqs])
        self.step = np.concatenate([np.arange(len(s.force)) for s in seqs])
        self.rid = np.concatenate([np.full(len(s.force), s.rid, dtype=object) for s in seqs])

    def __len__(self) -> int:
        return len(self.force)

    def __getitem__(self, i: int) -> int:
        return i


class SutureDataModule(L.LightningDataModule):
    """Frames of one fold. Batches: ``image`` (B, 3, h, w) in [-1, 1], ``pos`` (B, 3), ``y`` (B,) N,
    ``rec`` (B,) index into ``all_ids``, ``step`` (B,) frame index in its sequence."""

    def __init__(self, store: RecordingStore, train_ids: list[str], val_ids: list[str], test_ids: list[str], rig: Rig,
                 input_hw: tuple[int, int], batch_size: int = 10, frames_per_epoch: int = 0, augment: AugmentSpec | None = None,
                 eval_batch_size: int = 64, frame_cache_mb: float = 1024.0) -> None:
        super().__init__()
        self.frames = FrameCache(store, frame_cache_mb)   # frames read per batch, decoded ones cached up to the budget
        self.store, self.rig, self.input_hw = store, rig, tuple(int(v) for v in input_hw)
        self.ids = {"train": list(train_ids), "val": list(val_ids), "test": list(test_ids)}
        self.batch_size, self.frames_per_epoch, self.eval_batch_size = int(batch_size), int(frames_per_epoch), int(eval_batch_size)
        self.augment = augment or AugmentSpec()
        self.sequences: dict[str, Sequence] = {}
        self.splits: dict[str, _Frames] = {}

    @property
    def all_ids(self) -> list[str]:
        return [r for split in ("train", "val", "test") for r in self.ids[split]]

    def setup(self, stage: str | None = None) -> None:
        if self.splits:
            return
        for rid in dict.fromkeys(self.all_ids):
            self.sequences[rid] = Sequence(rid, self.rig.normalise(self.store.read(rid, "tool_pos")),
                                           self.store.read(rid, "force").astype(np.float32), self.store.read(rid, "time"))
        index = {rid: i for i, rid in enumerate(self.all_ids)}
        self.rec_index = index
        for split, ids in self.ids.items():
            if ids:
                self.splits[split] = _Frames([self.sequences[r] for r in ids], index)

    def arrays(self, split: str) -> dict[str, np.ndarray]:
        """Per frame of ``split``: pos (N, 3), y (N,), rec (N,), step (N,)."""
        d = self.splits[split]
        return {"pos": d.pos, "y": d.force, "rec": d.rec, "step": d.step}

    def target_stats(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and SD (1,) N of the tension over the training frames (the modules standardise their targets)."""
        if "train" not in self.splits:
            raise ConfigError("target statistics come from the training sequences only, and this fold has none")
        f = self.splits["train"].force
        return np.array([f.mean()]), np.array([max(float(f.std()), 1e-6)])

    def _collate(self, split: str, train: bool):
        d = self.splits[split]

        def collate(idx: list[int]) -> dict[str, torch.Tensor]:
            i = np.asarray(idx)
            image = preprocess(torch.from_numpy(self.frames.get(d.rid[i], d.step[i])), self.input_hw, self.augment if train else None)
            return {"image": image, "pos": torch.from_numpy(d.pos[i]), "y": torch.from_numpy(d.force[i]),
                    "rec": torch.from_numpy(d.rec[i]), "step": torch.from_numpy(d.step[i])}

        return collate

    def frame_loader(self, split: str, train: bool = False) -> DataLoader:
        d = self.splits[split]
        if train:
            n = self.frames_per_epoch or len(d)
            return DataLoader(d, batch_size=self.batch_size, sampler=RandomSampler(d, num_samples=n), collate_fn=self._collate(split, True))
        return DataLoader(d, batch_size=self.eval_batch_size, shuffle=False, collate_fn=self._collate(split, False))

    def train_dataloader(self) -> DataLoader:
        return self.frame_loader("train", train=True)

    def val_dataloader(self) -> DataLoader:
        return self.frame_loader("val")

    def predict_dataloader(self) -> DataLoader:
        return self.frame_loader("test")


POSITION_DIM = 6  # per-frame position inputs of the temporal networks: position, displacement since the grasp


def position_inputs(pos: np.ndarray, rec: np.ndarray) -> np.ndarray:
    """(N, 3) rig-normalised tool positions of contiguous sequences (``rec`` (N,) labels them) ->
    (N, 6): the position, then its displacement from the sequence's first frame (where the tool
    grasped the thread), in travel units. The stitch position differs per sequence, so the tension
    follows the pull since the grasp, not where the tool is; a window of T = 32 steps (3.2 s at the
    default 10 Hz) rarely reaches the grasp, so without it the network cannot see the pull that the
    ridge baseline reads off its ``displacement`` features (departure from the paper, which feeds the
    position alone: the same information the baseline gets)."""
    pos = np.asarray(pos, dtype=np.float32)
    first = np.concatenate([np.repeat(pos[s:s + 1], n, 0) for s, n in _runs(np.asarray(rec))]) if len(pos) else pos
    return np.concatenate([pos, pos - first], 1).astype(np.float32)


def causal_windows(n: int, window: int) -> np.ndarray:
    """(n, window) indices of the ``window`` steps ending at each step, the first index repeated
    before a sequence's start."""
    return np.maximum(np.arange(n)[:, None] - np.arange(window - 1, -1, -1)[None, :], 0)


class FeatureWindows(L.LightningDataModule):
    """Stage 2 data. Batches: ``frames`` (U, D [+ 6]) the features (and ``position_inputs`` with
    ``use_position``) of the frames the batch's windows cover, ``index`` (B, window) into them,
    ``y`` (B,) force at each window's last step, ``rec``, ``step``; training batches are random
    chunks of ``chunk`` consecutive windows (``ChunkSampler``).
    ``stats``: the training frames' feature mean and SD (the module standardises with them)."""

    def __init__(self, base: SutureDataModule, encoder: Any, window: int, use_position: bool = True, batch_size: int = 64,
                 windows_per_epoch: int = 0, feature_cache: dict | None = None, chunk: int = 16, position_only: bool = False) -> None:
        super().__init__()
        if position_only and not use_position:
            raise ConfigError("position_only windows need use_position=True (they hold nothing else)")
        self.position_only = bool(position_only)  # no encoder: the windows hold the position inputs alone
        self.chunk = int(chunk)
        self.base, self.encoder, self.window, self.use_position = base, encoder, int(window), bool(use_position)
        self.ids, self.batch_size, self.windows_per_epoch = base.ids, int(batch_size), int(windows_per_epoch)
        self._feats: dict[str, np.ndarray] = feature_cache if feature_cache is not None else {}  # shared by the heads of one encoder

    def features(self, split: str) -> np.ndarray:
        """(N, D) pooled encoder features of every frame of ``split`` (no augmentation); (N, 0)
        without an encoder (a position-only network: the windows hold the position inputs alone)."""
        if self.position_only:
            self.base.setup()
            return np.zeros((len(self.base.splits[split].force), 0), dtype=np.float32)
        if split not in self._feats:
            self.base.setup()
            enc = self.encoder.eval()
            out = []
            with torch.inference_mode():
                for batch in self.base.frame_loader(split):
                    out.append(enc.features(batch["image"]).float().numpy())
            self._feats[split] = np.concatenate(out)
        return self._feats[split]

    @property
    def feature_dim(self) -> int:
        return 0 if self.position_only else int(self.encoder.feature_dim)

    def stats(self) -> tuple[np.ndarray, np.ndarray]:
        """Mean and SD of the per-frame inputs over the training frames: the features with a
        regularised SD (sqrt(var + (0.1 x RMS SD)^2): a feature nearly constant in training, a ReLU
        off on every training frame, is not blown up on test), then the normalised tool position
        inputs (``use_position``: position and displacement since the grasp, ``position_inputs``),
        their SD divided by sqrt(D / 6): standardised, each of the D features and each position input
        would weigh the same, and the 6 position inputs would be swamped by the D = 384 features (whose
        shift on an unseen view then decides the output); balanced, the position block carries as much
        input variance as the feature block (not in the paper; chosen on principle and checked on the
        validation sequences; figures in conf/model/suture/proposed.yaml)."""
        if "train" not in self.base.splits:
            raise ConfigError("the temporal stage's input statistics come from the training sequences only, and this fold has none "
                             "(never from validation or test sequences)")
        split = "train"
        f = self.features(split)
        if f.shape[1] == 0:  # position only: the position inputs standardised, nothing to balance against
            d = self.base.splits[split]
            pos = position_inputs(d.pos, d.rec)
            return pos.mean(0), np.maximum(pos.std(0), 1e-6)
        sd = f.std(0)
        floor = 0.1 * float(np.sqrt(np.mean(sd**2))) + 1e-6
        mean, sd = f.mean(0), np.sqrt(sd**2 + floor**2)
        if self.use_position:
            d = self.base.splits[split]
            pos = position_inputs(d.pos, d.rec)
            balance = np.sqrt(f.shape[1] / pos.shape[1])  # the position block as strong as all the features together
            mean, sd = np.r_[mean, pos.mean(0)], np.r_[sd, np.maximum(pos.std(0), 1e-6) / balance]
        return mean, sd

    def _windows(self, split: str) -> tuple[np.ndarray, np.ndarray]:
        """(N, D [+ 6]) per-frame inputs and (N, window) causal window indices of ``split``."""
        d = self.base.splits[split]
        f = self.features(split)
        x = np.concatenate([f, position_inputs(d.pos, d.rec)], 1).astype(np.float32) if self.use_position else f.astype(np.float32)
        idx = np.concatenate([start + causal_windows(n, self.window) for start, n in _runs(d.rec)])
        return x, idx

    def tensors(self, split: str) -> dict[str, np.ndarray]:
        """x (N, window, D [+ 6]), y (N,), rec (N,), step (N,) for every frame of ``split``."""
        d = self.base.splits[split]
        x, idx = self._windows(split)
        return {"x": x[idx], "y": d.force, "rec": d.rec, "step": d.step}

    def arrays(self, split: str) -> dict[str, np.ndarray]:
        return self.base.arrays(split)

    def target_stats(self) -> tuple[np.ndarray, np.ndarray]:
        return self.base.target_stats()

    def setup(self, stage: str | None = None) -> None:
        self.base.setup(stage)

    def _loader(self, split: str, train: bool) -> DataLoader:
        d = self.base.splits[split]
        x, idx = self._windows(split)

        def collate(ends: list[int]) -> dict[str, torch.Tensor]:
            # the frames the batch's windows share are sent once: ``frames`` (U, D) and ``index`` (B, window) into them
            w = idx[np.asarray(ends)]
            unique, inverse = np.unique(w, return_inverse=True)
            e = np.asarray(ends)
            return {"frames": torch.from_numpy(x[unique]), "index": torch.from_numpy(inverse.reshape(w.shape)),
                    "y": torch.from_numpy(d.force[e]), "rec": torch.from_numpy(d.rec[e]), "step": torch.from_numpy(d.step[e])}

        if not train:
            return DataLoader(range(len(idx)), batch_size=self.batch_size, shuffle=False, collate_fn=collate)
        n = self.windows_per_epoch or len(idx)
        return DataLoader(range(len(idx)), batch_sampler=ChunkSampler(_runs(d.rec), n, self.batch_size, self.chunk), collate_fn=collate)

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", False)

    def predict_dataloader(self) -> DataLoader:
        return self._loader("test", False)


class ChunkSampler:
    """Training batches of ``batch_size`` windows made of random chunks of ``chunk`` consecutive
    windows (each from a random sequence and start), ``n`` windows per epoch: consecutive windows
    share most of their frames, so the per-frame layers run on far fewer frames than B x window."""

    def __init__(self, runs: list[tuple[int, int]], n: int, batch_size: int, chunk: int) -> None:
        self.runs, self.n, self.batch_size, self.chunk = runs, int(n), int(batch_size), max(1, int(chunk))

    def __len__(self) -> int:
        return max(1, self.n // self.batch_size)

    def __iter__(self):
        lengths = np.array([n for _, n in self.runs], dtype=float)
        for _ in range(len(self)):
            batch: list[int] = []
            while len(batch) < self.batch_size:
                k = int(torch.multinomial(torch.from_numpy(lengths), 1))
                start, length = self.runs[k]
                c = min(self.chunk, length, self.batch_size - len(batch))
                s = int(torch.randint(0, length - c + 1, (1,)))
                batch += list(range(start + s, start + s + c))
            yield batch


def _runs(rec: np.ndarray) -> list[tuple[int, int]]:
    """(start, length) of each run of equal values (the frames of one sequence are contiguous)."""
    change = np.flatnonzero(np.diff(rec)) + 1
    starts = np.r_[0, change]
    ends = np.r_[change, len(rec)]
    return [(int(s), int(e - s)) for s, e in zip(starts, ends, strict=True)]
