"""Per-recording sequences of the palpation task at the common rate: backbone features of the
frames (cached once per backbone, weights, input size, store and recording), the 18 IMU channels,
the tool kinematics (when logged), the tissue's Young's modulus and the force targets."""

from __future__ import annotations

import fcntl
import hashlib
import logging
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from core.errors import DataValidationError
from datasets.palpation.resample import common_length, fourier_resample
from datasets.progress import bar_disabled
from datasets.store.reader import RecordingStore

log = logging.getLogger(__name__)

AXES = {"fx": 0, "fy": 1, "fz": 2}


@dataclass(frozen=True)
class SequenceSpec:
    """Common rate (Hz), tolerance on unequal stream durations (s), force axes to predict."""

    rate_hz: float = 6.0
    duration_tolerance_s: float = 0.5
    outputs: tuple[str, ...] = ("fz",)

    def __post_init__(self) -> None:
        object.__setattr__(self, "outputs", tuple(self.outputs))  # hashable, whatever sequence a config gave


@dataclass
class Sequence:
    """One recording at the common rate: video (T, 3, H, W) uint8 or None, imu (T, 18) or None,
    youngs_modulus (kPa, NaN when unknown), targets (T, n_out) N, kinematics (T, K) or None."""

    rec_id: str
    frames: np.ndarray | None
    imu: np.ndarray | None
    youngs_modulus: float
    targets: np.ndarray
    kinematics: np.ndarray | None = None
    samples: dict[str, tuple[int, int]] = field(default_factory=dict)   # stream -> (samples within the common duration, recorded)


def store_digest(store: RecordingStore) -> str:
    """Content hash of a store file (part of the feature-cache key)."""
    h = hashlib.sha1()
    with open(store.path, "rb") as f:
        for block in iter(lambda: f.read(1 << 22), b""):
            h.update(block)
    return h.hexdigest()[:16]


def load_sequence(store: RecordingStore, rec_id: str, spec: SequenceSpec, with_frames: bool = True) -> Sequence:
    """Resample one recording's streams to ``spec.rate_hz`` after aligning their start times.
    ``with_frames=False`` skips decoding the frames (their features are cached); the time grid is
    the same either way, as every stream's clock enters the common duration."""
    row = store.manifest.set_index("recording_id").loc[rec_id]
    t_force = store.read(rec_id, "time")
    streams = {"force": t_force}
    if store.has_channel(rec_id, "imu_time"):
        streams["imu"] = store.read(rec_id, "imu_time")
    if store.has_channel(rec_id, "kin_time"):
        streams["kinematics"] = store.read(rec_id, "kin_time")
    if store.has_channel(rec_id, "frame_time"):
        streams["frames"] = store.read(rec_id, "frame_time")
    t0 = {k: v - v[0] for k, v in streams.items()}
    durations = {k: float(v[-1] + (v[1] - v[0] if len(v) > 1 else 0.0)) for k, v in t0.items()}
    n_out, duration = common_length(durations, spec.rate_hz, spec.duration_tolerance_s, str(store.path), rec_id)
    force = store.read(rec_id, "force")
    n_axes = int(row.get("force_axes", force.shape[1]))
    want = [AXES[a] for a in spec.outputs]
    if n_axes == 1 and want != [AXES["fz"]]:
        raise DataValidationError(str(store.path), f"recording has one force axis (Fz) but outputs {list(spec.outputs)} were asked for",
                                  rec_id, "force")
    targets = fourier_resample(force[:, want], t0["force"], duration, n_out)
    imu = None
    if "imu" in streams:
        imu = np.concatenate([store.read(rec_id, "imu_left"), store.read(rec_id, "imu_right")], axis=1)
        imu = fourier_resample(imu, t0["imu"], duration, n_out)
    kin = fourier_resample(store.read(rec_id, "kinematics"), t0["kinematics"], duration, n_out) if "kinematics" in streams else None
    frames = None
    if "frames" in streams and with_frames:
        video = store.read(rec_id, "frames").astype(np.float32) / 255.0
        resampled = np.clip(fourier_resample(video, t0["frames"], duration, n_out), 0.0, 1.0).transpose(0, 3, 1, 2)
        # back to 8 bits: a quarter of the memory, and the one input both the feature cache and a
        # fine-tuned encoder see
        frames = np.rint(resampled * 255.0).astype(np.uint8)
    ym = float(row["youngs_modulus_kpa"]) if row.get("youngs_modulus_kpa") is not None else float("nan")
    samples = {k: (int(np.count_nonzero(v < duration - 1e-9)), len(v)) for k, v in t0.items()}
    return Sequence(rec_id, frames, imu, ym, targets, kin, samples)


_TOLD: set[tuple] = set()   # (store, rate) pairs whose resampling was reported in this process


def report_resampling(seqs: list[Sequence], rate_hz: float, store_path: str) -> str:
    """How many samples of each stream the resampling to ``rate_hz`` uses (those within each
    recording's common duration, its shortest stream; the Fourier method uses every one of them) of
    how many were recorded: logged at INFO once per store and rate in a process when any stream
    loses samples past the common duration, else at DEBUG. Returns the sentence."""
    used: dict[str, list[int]] = {}
    for q in seqs:
        for k, (u, n) in q.samples.items():
            tot = used.setdefault(k, [0, 0, 0])
            tot[0], tot[1], tot[2] = tot[0] + u, tot[1] + n, tot[2] + int(u < n)
    if not used:
        return ""
    parts = [f"{k} {u:,} of {n:,}" + (f" ({r} recording{'s' if r != 1 else ''} cut)" if r else "") for k, (u, n, r) in used.items()]
    text = (f"resampling {len(seqs)} recordings to {rate_hz:g} Hz over each one's common duration (its shortest stream) uses "
            + ", ".join(parts) + " samples; the rest lie past the shortest stream")
    dropped = any(u < n for u, n, _ in used.values())
    if (store_path, rate_hz) not in _TOLD:
        _TOLD.add((store_path, rate_hz))
        log.log(logging.INFO if dropped else logging.DEBUG, "%s", text)
    return text


class FeatureCache:
    """Backbone features of a recording's resampled frames, computed once and kept as .npy files
    under ``root/<backbone>-<weights>-<input>/<store digest>-<rate>-<version>/<recording>.npy``."""

    VERSION = "v2"  # of the encoding (uint8 frames); a change makes earlier files unused

    def __init__(self, root: str | Path, backbone: str, weights: str, input_size: int, store: RecordingStore, rate_hz: float,
                 batch_size: int = 64) -> None:
        self.backbone_name, self.weights, self.input_size = backbone, weights, int(input_size)
        tag = Path(str(weights)).stem if weights not in ("none", "imagenet") else weights
        self.dir = Path(root) / f"{backbone}-{tag}-{self.input_size}" / f"{store_digest(store)}-{rate_hz:g}Hz-{self.VERSION}"
        self.batch_size = batch_size
        self.store_path = str(store.path)
        self._model = None
        self.hits = self.misses = 0

    def path(self, rec_id: str) -> Path:
        return self.dir / f"{rec_id}.npy"

    def _encoder(self):
        if self._model is None:
            from models.backbones import build_backbone
            from models.video_encoder import VideoEncoder

            # building a network draws its initial weights from the global RNG: forked, so a process that
            # encodes trains exactly as one that finds every feature cached (a fresh clone = a warm cache)
            with torch.random.fork_rng(devices=[]):
                backbone, _ = build_backbone(self.backbone_name, self.weights, self.input_size)
            self._model = VideoEncoder(backbone, self.input_size, self.batch_size, checkpointing=False)
        return self._model

    def backbone(self) -> torch.nn.Module:
        """The backbone with the configured weights, built (and its weights loaded) once."""
        return self._encoder().backbone

    @torch.inference_mode()
    def encode(self, frames: np.ndarray) -> np.ndarray:
        """(T, 3, H, W) uint8 -> (T, D) features (resized, ImageNet-normalised)."""
        x = torch.from_numpy(np.ascontiguousarray(frames))[None]
        return self._encoder()(x)[0].float().numpy()

    def features(self, seq: Sequence) -> np.ndarray:
        p = self.path(seq.rec_id)
        if p.exists():
            self.hits += 1
            return np.load(p)
        if seq.frames is None:
            raise DataValidationError(self.store_path, "recording has no video but a video backbone was asked for", seq.rec_id, "frames")
        self.misses += 1
        feats = self.encode(seq.frames).astype(np.float32)
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = p.with_name(f".{p.name}.tmp-{os.getpid()}.npy")
        np.save(tmp, feats)
        os.replace(tmp, p)
        return feats

    def fill(self, seqs: list[Sequence], progress: bool | None = True, workers: int = 1) -> dict[str, np.ndarray]:
        """The features of every sequence, encoding the missing ones. Processes filling the same cache at
        once share the work: each encodes a recording only under its lock (``.<rec>.npy.lock``, taken
        without waiting), skips the ones another process holds and reads them once written.
        ``workers`` > 1 forks that many - 1 helpers that claim recordings the same way (a cold cache
        in 1 / workers of the time; each recording is encoded whole by one process, so the features
        are the same bytes for any count); a helper that dies releases its lock and its recording is
        encoded here."""
        todo = [s for s in seqs if not self.path(s.rec_id).exists()]
        helpers = self._start_helpers(todo, int(workers))
        try:
            encoded = self._fill_todo(todo, progress)
        finally:
            for p in helpers:
                p.join()
        failed = [p.exitcode for p in helpers if p.exitcode]
        if failed:
            log.warning("feature cache %s: %d of %d helper processes failed (exit codes %s); their recordings were encoded here",
                        self.dir, len(failed), len(helpers), failed)
        out = {s.rec_id: self.features(s) for s in seqs}
        if encoded or helpers:
            log.info("feature cache %s: %d recordings encoded here, %d by %d helper process(es), %d reused", self.dir, encoded,
                     len(todo) - encoded, len(helpers), len(seqs) - len(todo))
        return out

    def _start_helpers(self, todo: list[Sequence], workers: int) -> list:
        """Forked processes that encode the recordings of ``todo`` they can claim (none for < 2 recordings)."""
        if workers < 2 or len(todo) < 2:
            return []
        import multiprocessing

        ctx = multiprocessing.get_context("fork")
        helpers = [ctx.Process(target=self._helper, args=(todo,), daemon=True) for _ in range(min(workers, len(todo)) - 1)]
        for p in helpers:
            p.start()
        return helpers

    def _helper(self, todo: list[Sequence]) -> None:
        """A forked helper's work: claim and encode what nobody holds, then leave without the parent's exit handlers."""
        code = 0
        try:
            torch.set_num_threads(1)
            for s in todo:
                with self._claim(s.rec_id) as mine:
                    if mine and not self.path(s.rec_id).exists():
                        self.features(s)
        except BaseException:   # the parent encodes what is left; its warning names the exit code
            code = 1
        os._exit(code)

    def _fill_todo(self, todo: list[Sequence], progress: bool | None) -> int:
        """Claim, encode and wait for the recordings of ``todo``; the number encoded in this process."""
        encoded = 0
        # progress None: tqdm's own choice (a bar on a terminal, none in a redirected log)
        bar = tqdm(total=len(todo), desc=f"features {self.backbone_name}", disable=True if not todo else bar_disabled(progress))
        while todo:
            waiting = []
            for s in todo:
                if self.path(s.rec_id).exists():
                    bar.update(1)
                    continue
                with self._claim(s.rec_id) as mine:
                    if mine and not self.path(s.rec_id).exists():
                        self.features(s)
                        encoded += 1
                if self.path(s.rec_id).exists():
                    bar.update(1)
                else:
                    waiting.append(s)   # another process is encoding it
            if waiting and len(waiting) == len(todo):
                time.sleep(0.2)
            todo = waiting
        bar.close()
        return encoded

    @contextmanager
    def _claim(self, rec_id: str) -> Iterator[bool]:
        """Whether this process holds the recording's encoding lock (non-blocking ``flock``)."""
        self.dir.mkdir(parents=True, exist_ok=True)
        with open(self.dir / f".{rec_id}.npy.lock", "w") as fh:
            try:
                fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                yield False
                return
            try:
                yield True
            finally:
                fcntl.flock(fh, fcntl.LOCK_UN)
