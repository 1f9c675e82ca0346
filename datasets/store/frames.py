"""How a store keeps its frame channels: raw uint8 (one frame per HDF5 chunk), one encoded image
per sample (PNG, lossless; JPEG with a quality) in a variable-length byte dataset, or a reference to
the source video (``video_ref``: the frame indices (T,) int64, the video's path, size and
modification time, and how each frame was fitted; frames are decoded from the video on demand). The
choice is per store (the file attribute ``frame_encoding``) and per channel (dataset attributes
``encoding``, ``frame_shape``); the reader decodes transparently, so a datamodule sees (T, H, W[, C])
uint8 whatever the encoding.

Measured (issue "Real recordings"): noisy 64 px frames do not shrink under HDF5's lzf / gzip filters
(ratio 1.0-1.1); per-frame JPEG at quality 95 saves about 4.6x at about 3 grey levels of error.
``make bench`` (400 textured 224 px frames): a video_ref store plus its MJPG source video take 74x
less disk than raw, read at 0.11x raw's frames/s in random order and 0.31x in order.
"""

from __future__ import annotations

import os
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import h5py
import numpy as np

from core.errors import ConfigError, DataValidationError
from datasets.store.files import select_files

ENCODINGS = ("raw", "png", "jpeg", "video_ref")
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")  # frames of a folder an importer reads


def fit_frame(img: np.ndarray, hw: tuple[int, int] | None) -> np.ndarray:
    """A decoded BGR frame (H0, W0, 3) -> RGB (H, W, 3), resized with area interpolation to ``hw``
    (None: as recorded). What importers store and what a ``video_ref`` read gives back."""
    if hw is None or img.shape[:2] == tuple(hw):
        return np.ascontiguousarray(img[..., ::-1])
    return np.ascontiguousarray(cv2.resize(img, (int(hw[1]), int(hw[0])), interpolation=cv2.INTER_AREA)[..., ::-1])


@dataclass(frozen=True)
class VideoSource:
    """The video file a ``video_ref`` channel refers to: its resolved path, size (bytes) and
    modification time (ns) at import, and ``hw``, the (H, W) its frames were fitted to (None: as
    recorded; see ``fit_frame``)."""

    path: str
    size: int
    mtime_ns: int
    hw: tuple[int, int] | None = None

    @classmethod
    def of(cls, path: str | Path, hw: tuple[int, int] | None = None) -> VideoSource:
        p = Path(path).resolve()
        st = p.stat()
        return cls(str(p), int(st.st_size), int(st.st_mtime_ns), None if hw is None else (int(hw[0]), int(hw[1])))


@dataclass(frozen=True)
class FrameEncoding:
    """``kind``: raw | png | jpeg | video_ref; ``quality``: JPEG quality 1-100 (ignored otherwise).

    ``video_ref`` needs each recording's source video: an importer puts its ``VideoSource`` in
    ``sources[recording_id]`` before adding the recording (``write_frames`` refuses one without)."""

    kind: str = "raw"
    quality: int = 95
    sources: dict[str, VideoSource] = field(default_factory=dict, compare=False, hash=False, repr=False)

    def __post_init__(self) -> None:
        if self.kind not in ENCODINGS:
            raise ConfigError(f"frame encoding '{self.kind}' is not one of {ENCODINGS}")
        if not 1 <= int(self.quality) <= 100:
            raise ConfigError(f"JPEG quality must be in 1..100, got {self.quality}")

    @classmethod
    def from_config(cls, cfg) -> "FrameEncoding":
        """From a string ('jpeg') or a node {kind, quality}; None -> raw."""
        if cfg is None:
            return cls()
        if isinstance(cfg, str):
            return cls(cfg)
        return cls(str(cfg.get("kind", "raw")), int(cfg.get("quality", 95)))

    @property
    def label(self) -> str:
        return f"jpeg{self.quality}" if self.kind == "jpeg" else self.kind

    @property
    def is_reference(self) -> bool:
        return self.kind == "video_ref"

    def encode(self, frame: np.ndarray) -> np.ndarray:
        """One (H, W[, C]) uint8 frame -> its encoded bytes as a uint8 vector."""
        params = [cv2.IMWRITE_JPEG_QUALITY, int(self.quality)] if self.kind == "jpeg" else [cv2.IMWRITE_PNG_COMPRESSION, 3]
        ok, buf = cv2.imencode(".jpg" if self.kind == "jpeg" else ".png", np.ascontiguousarray(frame), params)
        if not ok:
            raise ConfigError(f"cannot encode a frame of shape {frame.shape} as {self.kind}")
        return buf.reshape(-1)


def write_frames(grp: h5py.Group, name: str, frames: np.ndarray, encoding: FrameEncoding) -> h5py.Dataset:
    """Write a (T, H, W[, C]) uint8 channel into ``grp`` with ``encoding``."""
    frames = np.asarray(frames)
    if encoding.kind == "raw":
        ds = grp.create_dataset(name, data=frames, chunks=(1, *frames.shape[1:]) if len(frames) else None)
    elif encoding.is_reference:
        rec_id = grp.name.rsplit("/", 1)[-1]
        src = encoding.sources.get(rec_id)
        if src is None:
            raise ConfigError(f"recording {rec_id}: frame encoding video_ref needs the source video (an importer reading a video "
                             "file registers it); use raw, png or jpeg for frames from elsewhere")
        ds = grp.create_dataset(name, data=np.arange(len(frames), dtype=np.int64))   # the source's frame index of each sample
        ds.attrs.update({"source_path": src.path, "source_size": src.size, "source_mtime_ns": src.mtime_ns,
                         "fit_hw": np.asarray(src.hw if src.hw is not None else (0, 0), dtype=np.int64),
                         "frame_shape": np.asarray(frames.shape[1:], dtype=np.int64), "frame_dtype": str(frames.dtype)})
    else:
        ds = grp.create_dataset(name, shape=(len(frames),), dtype=h5py.vlen_dtype(np.uint8))
        for i, f in enumerate(frames):
            ds[i] = encoding.encode(f)
        ds.attrs["frame_shape"] = np.asarray(frames.shape[1:], dtype=np.int64)
        ds.attrs["frame_dtype"] = str(frames.dtype)
        if encoding.kind == "jpeg":
            ds.attrs["quality"] = int(encoding.quality)
    ds.attrs["encoding"] = encoding.kind
    return ds


def encoding_of(ds: h5py.Dataset) -> str:
    enc = ds.attrs.get("encoding", "raw")
    return enc.decode() if isinstance(enc, bytes) else str(enc)


def is_encoded(ds: h5py.Dataset) -> bool:
    return encoding_of(ds) != "raw"


def frame_shape(ds: h5py.Dataset) -> tuple[int, ...]:
    """(T, H, W[, C]) of a frame channel, raw or encoded, without decoding anything."""
    if is_encoded(ds):
        return (ds.shape[0], *(int(v) for v in ds.attrs["frame_shape"]))
    return tuple(ds.shape)


def _attr_str(ds: h5py.Dataset, name: str) -> str:
    v = ds.attrs[name]
    return v.decode() if isinstance(v, bytes) else str(v)


class VideoRefReader:
    """Decodes the frames of ``video_ref`` channels from their source videos with OpenCV: an open
    capture per source (at most ``max_videos``; a frame ahead of the last read within ``max_skip`` is
    reached by grabbing, one further away by seeking) and the last ``max_frames`` decoded frames
    cached. A source whose size or modification time differs from the import's, or that is gone, is a
    ``DataValidationError`` naming the video, the store's recording and channel."""

    def __init__(self, max_frames: int = 256, max_videos: int = 4, max_skip: int = 32) -> None:
        self.max_frames, self.max_videos, self.max_skip = int(max_frames), int(max_videos), int(max_skip)
        self._frames: OrderedDict[tuple, np.ndarray] = OrderedDict()   # (path, index, fit) -> frame
        self._caps: OrderedDict[str, list] = OrderedDict()   # path -> [capture, index of the next frame it decodes]
        self.decoded = self.hits = 0

    def _check(self, ds: h5py.Dataset) -> tuple[str, str, tuple[int, int] | None]:
        path, rec = _attr_str(ds, "source_path"), ds.parent.name.rsplit("/", 1)[-1]
        channel = ds.name.rsplit("/", 1)[-1]
        try:
            st = os.stat(path)
        except OSError:
            raise DataValidationError(path, f"the source video of store {ds.file.filename} is gone (moved or deleted since import); "
                                      "put it back or import again", rec, channel) from None
        size, mtime = int(ds.attrs["source_size"]), int(ds.attrs["source_mtime_ns"])
        if st.st_size != size or st.st_mtime_ns != mtime:
            raise DataValidationError(path, f"the source video of store {ds.file.filename} changed since import (size {st.st_size} B, "
                                      f"was {size} B; modified {st.st_mtime_ns} ns, was {mtime} ns); import again", rec, channel)
        hw = tuple(int(v) for v in ds.attrs["fit_hw"])
        return path, rec, (None if hw == (0, 0) else hw)  # type: ignore[return-value]

    def _capture(self, path: str, rec: str, channel: str) -> list:
        if path in self._caps:
            self._caps.move_to_end(path)
            return self._caps[path]
        cap = cv2.VideoCapture(path)
        if not cap.isOpened():
            raise DataValidationError(path, "OpenCV cannot open the source video", rec, channel)
        self._caps[path] = [cap, 0]
        while len(self._caps) > self.max_videos:
            self._caps.popitem(last=False)[1][0].release()
        return self._caps[path]

    def _decode(self, path: str, index: int, rec: str, channel: str) -> np.ndarray:
        entry = self._capture(path, rec, channel)
        cap, pos = entry
        if not pos <= index <= pos + self.max_skip:
            cap.set(cv2.CAP_PROP_POS_FRAMES, float(index))
            pos = int(cap.get(cv2.CAP_PROP_POS_FRAMES))
            if pos != index:
                raise DataValidationError(path, f"cannot seek to frame {index} (the capture is at {pos})", rec, channel)
        while pos < index:
            if not cap.grab():
                raise DataValidationError(path, f"the video ends before frame {index}", rec, channel)
            pos += 1
        ok, img = cap.read()
        if not ok:
            raise DataValidationError(path, f"frame {index} cannot be decoded (the video is shorter than at import?)", rec, channel)
        entry[1] = index + 1
        self.decoded += 1
        return img

    def read(self, ds: h5py.Dataset, sl=None) -> np.ndarray:
        """Frames ``sl`` of a video_ref channel (None: all; an int; a slice or indices), (n, H, W, C) uint8."""
        path, rec, hw = self._check(ds)
        channel = ds.name.rsplit("/", 1)[-1]
        shape = tuple(int(v) for v in ds.attrs["frame_shape"])
        one = isinstance(sl, (int, np.integer))
        indices = np.atleast_1d(ds[()] if sl is None else ds[sl]).astype(np.int64)
        out = np.empty((len(indices), *shape), dtype=np.uint8)
        for j, index in enumerate(indices):
            key = (path, int(index), hw)
            frame = self._frames.get(key)
            if frame is None:
                frame = fit_frame(self._decode(path, int(index), rec, channel), hw)
                if frame.shape != shape:
                    raise DataValidationError(path, f"frame {index} decodes to {frame.shape}, the store says {shape}", rec, channel)
                self._frames[key] = frame
                while len(self._frames) > self.max_frames:
                    self._frames.popitem(last=False)
            else:
                self.hits += 1
                self._frames.move_to_end(key)
            out[j] = frame
        return out[0] if one else out

    def close(self) -> None:
        for cap, _ in self._caps.values():
            cap.release()
        self._caps.clear()
        self._frames.clear()


def read_frames(ds: h5py.Dataset, sl=None, videos: VideoRefReader | None = None) -> np.ndarray:
    """Frames ``sl`` (None: all; an int: one frame; a slice or increasing indices) decoded to uint8;
    ``videos`` decodes video_ref channels (a temporary reader when None)."""
    if not is_encoded(ds):
        return ds[()] if sl is None else ds[sl]
    if encoding_of(ds) == "video_ref":
        if videos is not None:
            return videos.read(ds, sl)
        reader = VideoRefReader()
        try:
            return reader.read(ds, sl)
        finally:
            reader.close()
    shape = tuple(int(v) for v in ds.attrs["frame_shape"])
    flag = cv2.IMREAD_UNCHANGED

    def decode(buf: np.ndarray) -> np.ndarray:
        img = cv2.imdecode(np.asarray(buf, dtype=np.uint8), flag)
        if img is None or img.shape != shape:
            raise ConfigError(f"{ds.name}: a stored frame does not decode to {shape}")
        return img

    if isinstance(sl, (int, np.integer)):
        return decode(ds[int(sl)])
    bufs = ds[()] if sl is None else ds[sl]
    if len(bufs) == 0:
        return np.zeros((0, *shape), dtype=np.uint8)
    return np.stack([decode(b) for b in bufs])


def _image_files(folder: Path, rec_id: str, exclude: Sequence[str] | None) -> list[Path]:
    """The image files of a frame folder, sorted by name, ``exclude`` globs left out; none is an error."""
    try:
        files = [f for f in select_files([str(folder / "*")], exclude) if f.suffix.lower() in IMAGE_SUFFIXES]
    except FileNotFoundError:
        files = []
    if not files:
        raise DataValidationError(str(folder), f"folder has no image files ({', '.join(IMAGE_SUFFIXES)})", rec_id, "video")
    return files


def _read_image(path: Path, rec_id: str) -> np.ndarray:
    """One BGR image file; an unreadable one is an error naming it."""
    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise DataValidationError(str(path), "unreadable image", rec_id, "video")
    return img


def decode_source_frames(path: Path, rec_id: str, fit: Callable[[np.ndarray], np.ndarray],
                         exclude: Sequence[str] | None = None) -> list[np.ndarray]:
    """The frames of a lab's video: a video file (decoded by OpenCV) or a folder of images (sorted by
    name, ``exclude`` globs left out), each BGR frame passed through ``fit`` (resize, colour order).
    Every failure is a ``DataValidationError`` naming the file and recording (field 'video')."""
    frames: list[np.ndarray] = []
    if path.is_dir():
        return [fit(_read_image(f, rec_id)) for f in _image_files(path, rec_id, exclude)]
    if not path.exists():
        raise DataValidationError(str(path), "video file does not exist", rec_id, "video")
    cap = cv2.VideoCapture(str(path))
    try:
        if not cap.isOpened():
            raise DataValidationError(str(path), "OpenCV cannot open this video", rec_id, "video")
        ok, img = cap.read()
        while ok:
            frames.append(fit(img))
            ok, img = cap.read()
    finally:
        cap.release()
    if not frames:
        raise DataValidationError(str(path), "no frame could be decoded (unreadable or empty video)", rec_id, "video")
    return frames


def source_frame_hw(path: Path, rec_id: str, exclude: Sequence[str] | None = None) -> tuple[int, int]:
    """(H, W) of the first frame of a lab's video (a video file, or a folder of images sorted by name,
    ``exclude`` globs left out), decoding that frame only; failures as ``decode_source_frames``'."""
    if path.is_dir():
        img = _read_image(_image_files(path, rec_id, exclude)[0], rec_id)
        return int(img.shape[0]), int(img.shape[1])
    if not path.exists():
        raise DataValidationError(str(path), "video file does not exist", rec_id, "video")
    cap = cv2.VideoCapture(str(path))
    try:
        ok, img = cap.read() if cap.isOpened() else (False, None)
    finally:
        cap.release()
    if not ok:
        raise DataValidationError(str(path), "no frame could be decoded (unreadable or empty video)", rec_id, "video")
    return int(img.shape[0]), int(img.shape[1])


def scan_video(path: Path, rec_id: str, fit: Callable[[np.ndarray], np.ndarray]) -> tuple[int, tuple[int, ...]]:
    """(frame count, fitted frame shape) of a video file, every frame decoded once and dropped (the
    memory of one frame: what a ``video_ref`` import needs). Failures, and frames of different
    fitted sizes, are ``DataValidationError``s naming the file and recording (field 'video')."""
    if not path.is_file():
        raise DataValidationError(str(path), "video file does not exist", rec_id, "video")
    cap = cv2.VideoCapture(str(path))
    n, shapes = 0, set()
    try:
        if not cap.isOpened():
            raise DataValidationError(str(path), "OpenCV cannot open this video", rec_id, "video")
        ok, img = cap.read()
        while ok:
            shapes.add(fit(img).shape)
            n += 1
            ok, img = cap.read()
    finally:
        cap.release()
    if not n:
        raise DataValidationError(str(path), "no frame could be decoded (unreadable or empty video)", rec_id, "video")
    if len(shapes) > 1:
        raise DataValidationError(str(path), f"frames of different sizes {sorted(shapes)[:3]}: set the frame size", rec_id, "video")
    return n, shapes.pop()
