"""Importer of real palpation recordings: a video file (anything OpenCV reads) or a folder of frames,
IMU, kinematics and force text files, and each recording's metadata, listed in an index CSV.

Index columns: recording_id, operator, tissue, task, force, and optionally youngs_modulus_kpa
(empty: not measured), video (a video file or a folder of images), frame_times (a text file with the
frames' times; otherwise frames are timed by their index at ``video_rate_hz``), imu (time + 9
channels per instrument), kinematics (time + any named columns: tool position, orientation,
velocity) and force (named columns time, fx, fy, fz, or a headerless single column of Fz at
``force_rate_hz``). Paths are relative to the index file. Without an index, ``files`` may name a
folder holding one folder per recording (its name the recording id): ``force.<csv|txt>``, a
``frames`` folder or a ``video.<mp4|avi|mov|mkv>`` file, optional ``imu.*``, ``kinematics.*`` and
``frame_times.*`` files, and the metadata (operator, tissue, task, youngs_modulus_kpa, any other
column) in ``meta.json`` or from ``filename_pattern`` matched on the folder's name. A lab may lack a stream: the manifest
records what is present (has_video, has_imu, has_kinematics, force_axes, the modulus as NaN) and a
model that needs an absent input refuses to run on it, naming the override that leaves it out.

Text files are read with the shared ``datasets.store.tabular.TextFormat`` (``text``: delimiter, one
character or 'whitespace'; comment; strip_trailing). Every clock has a unit (``time_units``: s | ms |
us | frame, the last a frame index timed at ``video_rate_hz``). A file with a header but no time
column is refused unless its time column is mapped to null (then, and only then, samples are timed
at the stream's rate). Frames are resized to ``frame_size`` (an int, [H, W], or null: the recorded
size up to ``max_frame_side``, logged) and stored with ``frame_encoding`` (raw by default; ``video_ref`` keeps a reference to a video
file and decodes the frames from it on demand). Kinematics columns are matched by name across
recordings (reordered to the first recording's; other columns refused). No input stream carries a
target: the force file's force columns are left out of the kinematics' default channels (a file
that holds force and kinematics) and refused, by name, among the channels or IMU columns listed. Streams are aligned at their start times
(as the paper does); durations that differ by more than ``duration_tolerance_s`` are an error.
Nothing is written unless every recording passes.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from core.errors import ConfigError, DataValidationError
from datasets.palpation.schema import IMU_CHANNELS, PALPATION_SCHEMA
from datasets.store.files import as_patterns, distinct_labels, filename_fields, read_index, select_files, unique_ids
from datasets.store.frames import FrameEncoding, VideoSource, decode_source_frames, fit_frame, scan_video, source_frame_hw
from datasets.store.tabular import TIME_SCALE, DelimitedTable, TextFormat
from datasets.store.writer import StoreWriter

log = logging.getLogger(__name__)

TIME_UNITS = (*TIME_SCALE, "frame")   # 'frame': a frame index, timed at video_rate_hz
STREAMS = ("force", "imu", "kinematics", "frames")


@dataclass
class PalpationImportConfig:
    """The ``importer.settings`` of the palpation importer (see conf/importer/palpation.yaml)."""

    frame_size: int | list[int] | None = None  # frames resized to this (an int: square; [H, W]); None: the recorded size, capped below
    max_frame_side: int | None = 128       # with frame_size None: a longer side above this is scaled down to it (aspect kept, logged); None: no cap
    video_rate_hz: float = 30.0            # frame rate when frames are timed by index; also the rate of a 'frame' time unit
    force_rate_hz: float = 1000.0          # rate of a headerless force file, or of one whose time column is mapped to null
    imu_rate_hz: float = 500.0             # rate of an IMU file whose time column is mapped to null
    kinematics_rate_hz: float = 100.0      # rate of a kinematics file whose time column is mapped to null
    duration_tolerance_s: float = 0.5
    force_scale: float = 1.0               # multiply to get N
    imu_columns: dict[str, list[Any]] = field(default_factory=lambda: {
        "time": "time", "left": [f"left_{c}" for c in IMU_CHANNELS], "right": [f"right_{c}" for c in IMU_CHANNELS]})
    force_columns: dict[str, Any] = field(default_factory=lambda: {"time": "time", "fx": "fx", "fy": "fy", "fz": "fz"})
    # kinematics: columns (names or indices) in order; null: every column but the time column
    kinematics_columns: dict[str, Any] = field(default_factory=lambda: {"time": "time", "channels": None})
    time_units: dict[str, str] = field(default_factory=lambda: {s: "s" for s in STREAMS})
    frame_time_column: Any = 0             # column of the frame_times file (name or 0-based index)
    text: dict[str, Any] = field(default_factory=dict)   # TextFormat of every text file (header: detected)
    frame_encoding: Any = "raw"            # raw | png | jpeg | video_ref (decoded from the video file on demand), or {kind: jpeg, quality: 95}
    frame_exclude: list[str] = field(default_factory=list)   # globs of image files in a frame folder to leave out
    filename_pattern: str | None = None    # regex on the force file's stem: named groups fill empty index columns and become manifest columns
    # split each recording into contiguous segments of this many seconds (ids <id>-seg00, -seg01, ...; manifest columns
    # source_recording, segment, segment_start_s; a remainder under half a segment is left out, logged); None: whole recordings
    segment_s: float | None = None

    def __post_init__(self) -> None:
        units = {s: "s" for s in STREAMS}
        units.update(dict(self.time_units or {}))
        bad = {k: v for k, v in units.items() if k not in STREAMS or v not in TIME_UNITS}
        if bad:
            raise ConfigError(f"importer.settings.time_units {bad}: streams are {STREAMS}, units {TIME_UNITS}")
        self.time_units = units
        self.imu_columns = {"time": "time", **dict(self.imu_columns)}
        self.kinematics_columns = {"time": "time", "channels": None, **dict(self.kinematics_columns or {})}
        _ = self.frame_hw  # validates frame_size
        if self.segment_s is not None and not float(self.segment_s) > 0:
            raise ConfigError(f"importer.settings.segment_s must be a positive number of seconds or null; got {self.segment_s!r}")
        if self.segment_s is not None and FrameEncoding.from_config(self.frame_encoding).is_reference:
            raise ConfigError("importer.settings.segment_s cannot split a video_ref store (its frames are decoded from the whole file): "
                             "use frame_encoding raw, png or jpeg")
        if self.max_frame_side is not None and int(self.max_frame_side) < 1:
            raise ConfigError(f"importer.settings.max_frame_side must be a positive int or null; got {self.max_frame_side!r}")

    @property
    def frame_hw(self) -> tuple[int, int] | None:
        """(H, W) frames are resized to, or None (as recorded)."""
        s = self.frame_size
        if s is None:
            return None
        hw = (int(s), int(s)) if isinstance(s, (int, float, str)) else tuple(int(v) for v in s)
        if len(hw) != 2 or min(hw) < 1:
            raise ConfigError(f"importer.settings.frame_size must be an int, [H, W] or null; got {s!r}")
        return hw

    @property
    def fmt(self) -> TextFormat:
        return TextFormat.from_config(self.text)

    def seconds(self, stream: str, t: np.ndarray) -> np.ndarray:
        """Times of ``stream`` in its configured unit -> seconds."""
        unit = self.time_units[stream]
        return t / self.video_rate_hz if unit == "frame" else t * TIME_SCALE[unit]

    @classmethod
    def from_config(cls, cfg) -> "PalpationImportConfig":
        from dataclasses import fields

        from omegaconf import OmegaConf

        data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
        valid = [f.name for f in fields(cls)]
        unknown = sorted(set(data) - set(valid))
        if unknown:
            raise ConfigError(f"importer.settings: unknown key(s) {unknown}; valid: {', '.join(valid)}")
        return cls(**data)


def reference_frames(path: Path, hw: tuple[int, int] | None, rec_id: str) -> np.ndarray:
    """(T, H, W, 3) uint8 of zeros without the memory (a broadcast view): the frame count and fitted
    shape of a video file, for a ``video_ref`` store, which decodes the frames from the file on demand."""
    n, shape = scan_video(path, rec_id, lambda img: fit_frame(img, hw))
    return np.broadcast_to(np.zeros(shape, dtype=np.uint8), (n, *shape))


def read_video(path: Path, size: int | tuple[int, int] | None, rec_id: str, exclude: list[str] | None = None) -> np.ndarray:
    """(T, H, W, 3) uint8 RGB from a video file or a folder of images (sorted by name, ``exclude``
    globs left out); resized to ``size`` (an int: square, (H, W), None: as recorded, which must then
    be one size)."""

    hw = None if size is None else ((int(size), int(size)) if isinstance(size, (int, np.integer)) else tuple(size))
    frames = decode_source_frames(path, rec_id, lambda img: fit_frame(img, hw), exclude)
    sizes = sorted({f.shape for f in frames})
    if len(sizes) > 1:
        raise DataValidationError(str(path), f"frames of different sizes {sizes[:3]}: set importer.settings.frame_size", rec_id, "video")
    return np.ascontiguousarray(np.stack(frames), dtype=np.uint8)


def _has_header(path: Path, fmt: TextFormat, rec_id: str) -> bool:
    """True when the first kept line's first field is not a number."""
    if not path.exists():
        raise DataValidationError(str(path), "file does not exist", rec_id)
    probe = DelimitedTable(path, rec_id, fmt=replace(fmt, header=False, column_names=None)) if path.stat().st_size else None
    if probe is None:
        raise DataValidationError(str(path), "file is empty", rec_id)
    try:
        float(probe.table.iloc[0, 0])
        return False
    except ValueError:
        return True


def _table(path: Path, cfg: PalpationImportConfig, rec_id: str) -> DelimitedTable:
    fmt = cfg.fmt
    return DelimitedTable(path, rec_id, fmt=replace(fmt, header=_has_header(path, fmt, rec_id)))


def stream_time(table: DelimitedTable, column: Any, stream: str, cfg: PalpationImportConfig, rate_hz: float, setting: str) -> np.ndarray:
    """Seconds of each row: the mapped time column in its unit, or (the column mapped to null, or a
    headerless file without one) the row index at ``rate_hz``. A headered file without the mapped
    column is refused, naming both ways out."""
    if column is None:
        return np.arange(len(table)) / rate_hz
    if not table.has(column):
        if not table.header:
            return np.arange(len(table)) / rate_hz
        raise DataValidationError(
            str(table.path), f"no time column {column!r} (columns: {list(table.table.columns)}): map it with "
            f"importer.settings.{setting}.time=<column>, or set importer.settings.{setting}.time=null to time the rows at "
            f"{rate_hz:g} Hz", table.rec_id, str(column))
    t = cfg.seconds(stream, table.numeric(column, "time"))
    steps = np.diff(t)
    if (steps <= 0).any():
        i = int(np.argmax(steps <= 0)) + 1
        raise DataValidationError(str(table.path), f"line {table.line(i)}: timestamps not strictly increasing", table.rec_id, str(column))
    return t - t[0]


def read_force(path: Path, cfg: PalpationImportConfig, rec_id: str) -> tuple[np.ndarray, np.ndarray, int, list[str]]:
    """(time (T,) s, force (T, 3) N with zeros for absent axes, number of axes present, the names of
    the force columns read: the targets, which no input stream may carry)."""
    table = _table(path, cfg, rec_id)
    if not table.header:
        if len(table.table.columns) != 1:
            raise DataValidationError(str(path), f"a headerless force file must hold one column (Fz); it has {len(table.table.columns)}: "
                                                 "add a header line naming the columns", rec_id, "force")
        fz = table.numeric(0, "fz") * cfg.force_scale
        force = np.zeros((len(fz), 3))
        force[:, 2] = fz
        return np.arange(len(fz)) / cfg.force_rate_hz, force, 1, []
    cols = cfg.force_columns
    t = stream_time(table, cols.get("time"), "force", cfg, cfg.force_rate_hz, "force_columns")
    present = [a for a in ("fx", "fy", "fz") if cols.get(a) is not None and table.has(cols[a])]
    if "fz" not in present:
        raise DataValidationError(str(path), f"no Fz column {cols.get('fz')!r}; columns: {list(table.table.columns)} "
                                             "(map it with importer.settings.force_columns.fz=<column>)", rec_id, str(cols.get("fz")))
    force = np.zeros((len(table), 3))
    for a in present:
        force[:, ("fx", "fy", "fz").index(a)] = table.numeric(cols[a], a) * cfg.force_scale
    return t, force, 3 if len(present) == 3 else 1, [table.column(cols[a], a)[0] for a in present]


def _targets_in(names: list[str], targets: list[str]) -> list[str]:
    """The ``names`` that are force targets (compared without case or surrounding blanks)."""
    keys = {str(t).strip().lower() for t in targets}
    return [n for n in names if str(n).strip().lower() in keys]


def refuse_targets(names: list[str], targets: list[str], stream: str, setting: str, path: Path, rec_id: str) -> None:
    """Refuse an input stream's channel that is a force target (the quantity the model predicts):
    a target among the inputs is a leak, whichever file it comes from."""
    leaked = _targets_in(names, targets)
    if leaked:
        raise DataValidationError(str(path), f"{stream} column {leaked[0]!r} is a force target (the force columns read: {targets}): "
                                             f"an input must not carry the force it predicts; leave it out of importer.settings.{setting}",
                                  rec_id, str(leaked[0]))


def read_imu(path: Path, cfg: PalpationImportConfig, rec_id: str, targets: list[str] = ()) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time (T,) s, left (T, 9), right (T, 9)) of a headered IMU file; a column that is one of the
    force ``targets`` is refused, naming it."""
    fmt = cfg.fmt
    table = DelimitedTable(path, rec_id, fmt=replace(fmt, header=True))
    t = stream_time(table, cfg.imu_columns.get("time"), "imu", cfg, cfg.imu_rate_hz, "imu_columns")
    sides = []
    for side in ("left", "right"):
        cols = cfg.imu_columns[side]
        if len(cols) != 9:
            raise DataValidationError(str(path), f"imu_columns.{side} needs 9 columns, got {len(cols)}", rec_id, side)
        refuse_targets([table.column(c, f"imu {side}")[0] for c in cols], list(targets), f"imu {side}", f"imu_columns.{side}", path, rec_id)
        sides.append(np.stack([table.numeric(c, f"imu {side}") for c in cols], axis=1).astype(np.float32))
    return t, sides[0], sides[1]


def read_kinematics(path: Path, cfg: PalpationImportConfig, rec_id: str, targets: list[str] = ()) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(time (T,) s, channels (T, K) float32, the K column names) of a headered kinematics file:
    any named columns (tool position, orientation, velocity; units as logged). The force
    ``targets`` are never inputs: the default set (``channels: null``) is every column but the time
    column and the targets (a file holding force and kinematics, say); a target listed in
    ``channels`` is refused, naming it."""
    fmt = cfg.fmt
    table = DelimitedTable(path, rec_id, fmt=replace(fmt, header=True))
    tcol = cfg.kinematics_columns.get("time")
    t = stream_time(table, tcol, "kinematics", cfg, cfg.kinematics_rate_hz, "kinematics_columns")
    chosen = cfg.kinematics_columns.get("channels")
    if chosen is None:
        time_name = table.column(tcol, "time")[0] if tcol is not None and table.has(tcol) else None
        left_out = _targets_in([c for c in table.table.columns if c != time_name], list(targets))
        chosen = [c for c in table.table.columns if c != time_name and c not in left_out]
        if left_out:
            log.info("recording %s: the force columns %s of %s are targets, not kinematics: left out of the default channels", rec_id, left_out, path)
    if not chosen:
        raise DataValidationError(str(path), "no kinematics columns besides the time column and the force targets", rec_id, "kinematics")
    names, values = [], []
    for c in chosen:
        name, _ = table.column(c, "kinematics")
        refuse_targets([name], list(targets), "kinematics", "kinematics_columns.channels", path, rec_id)
        names.append(name)
        values.append(table.numeric(c, "kinematics"))
    return t, np.stack(values, axis=1).astype(np.float32), names


def read_frame_times(path: Path, cfg: PalpationImportConfig, rec_id: str) -> np.ndarray:
    """Seconds of each frame from a frame_times file (column ``frame_time_column``, unit
    ``time_units.frames``; a 'frame' unit reads frame indices timed at ``video_rate_hz``)."""
    table = _table(path, cfg, rec_id)
    return stream_time(table, cfg.frame_time_column, "frames", cfg, cfg.video_rate_hz, "frame_time_column")


def _duration(t: np.ndarray) -> float:
    return float(t[-1] - t[0] + (np.median(np.diff(t)) if len(t) > 1 else 0.0))


INDEX_EXAMPLE = (
    "recording_id,operator,tissue,task,youngs_modulus_kpa,video,frame_times,imu,kinematics,force\n"
    "O1-T120-left-1,O1,T120,left,120,O1-T120-left-1/frames,,O1-T120-left-1/imu.csv,,O1-T120-left-1/force.csv\n"
    "(paths relative to the index; empty cells: not recorded), or importer.files=<a folder with one folder per recording: "
    "force.csv, frames/ or video.mp4, imu.csv, kinematics.csv, frame_times.txt, meta.json>")
FOLDER_STREAMS = {"force": "force", "imu": "imu", "kinematics": "kinematics", "frame_times": "frame_times"}   # index column -> file stem
TEXT_SUFFIXES = (".csv", ".txt", ".tsv", ".dat", ".log")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".m4v")


def folder_layout(root: Path, cfg: PalpationImportConfig) -> list[tuple[Path, str, dict[str, Any]]]:
    """The index rows of a folder of recordings: every sub-folder with a force file is one recording
    (id: the folder's name), its files found by stem (``FOLDER_STREAMS``; ``frames/`` or ``video.*``),
    its metadata from ``meta.json`` and, when set, ``filename_pattern`` on the folder's name. Rows are
    (recording folder, 'folder layout', row) with paths relative to the recording folder."""
    import json

    rows = []
    subs = sorted(d for d in root.iterdir() if d.is_dir())
    for d in subs:
        files = {f.stem.lower(): f for f in sorted(d.iterdir()) if f.is_file() and f.suffix.lower() in TEXT_SUFFIXES}
        if "force" not in files:
            continue
        row: dict[str, Any] = {"recording_id": d.name}
        for col, stem in FOLDER_STREAMS.items():
            row[col] = files[stem].name if stem in files else ""
        videos = [f for f in sorted(d.iterdir()) if f.is_file() and f.stem.lower() == "video" and f.suffix.lower() in VIDEO_SUFFIXES]
        row["video"] = "frames" if (d / "frames").is_dir() else (videos[0].name if videos else "")
        meta_file = d / "meta.json"
        if meta_file.exists():
            try:
                meta = json.loads(meta_file.read_text())
            except json.JSONDecodeError as exc:
                raise DataValidationError(str(meta_file), f"not valid JSON: {exc}", d.name, "meta.json") from None
            if not isinstance(meta, dict):
                raise DataValidationError(str(meta_file), "must hold one object of metadata keys", d.name, "meta.json")
            row.update({str(k): str(v) for k, v in meta.items() if k not in FOLDER_STREAMS and k != "video"})
            row["_fields"] = [k for k in meta if k not in ("recording_id", *FOLDER_STREAMS, "video")]
        if cfg.filename_pattern:
            found = filename_fields(d, cfg.filename_pattern)
            row.update({k: v for k, v in found.items() if not row.get(k)})
            row["_fields"] = list(dict.fromkeys([*row.get("_fields", []), *found]))
        rows.append((d, "folder layout", row))
    if not rows:
        raise DataValidationError(str(root), f"no recording folder (a sub-folder with a force.<{'|'.join(s[1:] for s in TEXT_SUFFIXES)}> "
                                             f"file) among {len(subs)} sub-folder(s), and no index CSV: give an index, e.g.\n{INDEX_EXAMPLE}",
                                  field="files")
    return rows


def import_palpation(index_csv: str | Path | list, out_path: str | Path, cfg: PalpationImportConfig) -> Path:
    """Import every recording listed in ``index_csv`` (one index file or a list of them) into one store."""
    indexes = [Path(p) for p in (index_csv if isinstance(index_csv, (list, tuple)) else [index_csv])]
    planned = []
    labels = distinct_labels([p for p in indexes if not p.is_dir()])
    for index_path in indexes:
        if index_path.is_dir():
            planned += folder_layout(index_path, cfg)
            continue
        index = read_index(index_path, ("recording_id", "force"), INDEX_EXAMPLE)
        for i, row in index.iterrows():
            row = {k: (v.strip() if isinstance(v, str) else v) for k, v in row.items()}
            if cfg.filename_pattern:
                found = filename_fields(index_path.parent / row["force"], cfg.filename_pattern)
                row.update({k: v for k, v in found.items() if not row.get(k)})
                row["_fields"] = list(found)   # file-name fields become manifest columns
            # default: the index file's name (with its folders where two index files share a name) and line
            row["recording_id"] = row.get("recording_id") or f"{labels[index_path.resolve()]}-line{i + 2}"
            planned.append((index_path, f"line {i + 2}", row))
    for source, where, row in planned:
        labels_missing = [col for col in ("operator", "tissue", "task") if not row.get(col)]
        if labels_missing:
            raise DataValidationError(str(source), f"{where}: no '{labels_missing[0]}' (an index column, a meta.json key or a "
                                                   "filename_pattern group)", row["recording_id"], labels_missing[0])
        for col in ("task", "tissue"):
            if "." in str(row[col]):
                raise DataValidationError(str(source), f"{where}: {col} '{row[col]}' holds a '.', which the per-cell metric names "
                                                       "(<metric>_<axis>.<task>.<tissue>) cannot; rename it", row["recording_id"], col)
    # a clash names both source lines and force files before anything is read
    unique_ids((r["recording_id"], f"{p}:{w} (force {r['force']})") for p, w, r in planned)
    encoding = FrameEncoding.from_config(cfg.frame_encoding)
    kin_ref: tuple[list[str], Path] | None = None   # the first recording's kinematics columns and file
    with StoreWriter(out_path, PALPATION_SCHEMA, frame_encoding=encoding) as writer:
        sizes_told: set[tuple] = set()
        for index_path, _, row in planned:
            base = index_path if index_path.is_dir() else index_path.parent   # a recording folder, or the index's folder
            rcfg = cfg
            if row.get("video") and cfg.frame_hw is None:   # the recorded size, up to the cap
                hw = capped_frame_hw(source_frame_hw(base / row["video"], row["recording_id"], cfg.frame_exclude),
                                     cfg.max_frame_side, sizes_told)
                rcfg = cfg if hw is None else replace(cfg, frame_size=list(hw))
            if encoding.is_reference and row.get("video"):   # refused before anything is decoded
                encoding.sources[row["recording_id"]] = video_source(base / row["video"], rcfg.frame_hw, row["recording_id"])
            rid, channels, meta = _recording(index_path, row, rcfg, reference=encoding.is_reference, base=base)
            if "kinematics" in channels:
                kin_ref = kin_ref or (meta["kinematics_columns"].split(), base / row["kinematics"])
                channels["kinematics"], meta["kinematics_columns"] = same_kinematics_columns(
                    channels["kinematics"], meta["kinematics_columns"].split(), kin_ref, base / row["kinematics"], rid)
            if cfg.segment_s is None:
                writer.add(rid, channels, meta)
                continue
            for seg_id, seg_channels, seg_meta in split_segments(rid, channels, meta, float(cfg.segment_s), str(index_path)):
                writer.add(seg_id, seg_channels, seg_meta)
    return Path(out_path)


SEGMENT_STREAMS = {"time": ("force",), "imu_time": ("imu_left", "imu_right"), "kin_time": ("kinematics",), "frame_time": ("frames",)}


def split_segments(rid: str, channels: dict[str, np.ndarray], meta: dict[str, Any], segment_s: float,
                   source: str) -> list[tuple[str, dict[str, np.ndarray], dict[str, Any]]]:
    """A recording's streams (each on its own clock from 0 s) cut into contiguous segments
    [k S, (k + 1) S) s: ids ``<rid>-seg<k>``, each stream's samples of the window with its clock
    from the window's start, the metadata with ``source_recording``, ``segment``, ``segment_start_s``
    and the segment's ``duration_s``. The last segment is kept when it spans at least half of S."""
    stray = set(channels) - set(SEGMENT_STREAMS) - {c for cs in SEGMENT_STREAMS.values() for c in cs}
    if stray:
        raise ConfigError(f"split_segments: channels {sorted(stray)} have no clock in SEGMENT_STREAMS")
    duration = float(meta["duration_s"])
    n_full = int(np.floor(duration / segment_s + 1e-9))
    n = n_full + int(duration - n_full * segment_s >= 0.5 * segment_s - 1e-9)
    if n == 0:
        raise DataValidationError(source, f"recording of {duration:.2f} s is shorter than half a segment "
                                          f"(importer.settings.segment_s {segment_s:g})", rid, "segment_s")
    if n * segment_s < duration - 1e-9:
        log.info("recording %s: %d segments of %g s; the last %.2f s (under half a segment) left out", rid, n, segment_s,
                 duration - n * segment_s)
    out = []
    for k in range(n):
        lo, hi = k * segment_s, min((k + 1) * segment_s, duration)
        seg: dict[str, np.ndarray] = {}
        for clock, streams in SEGMENT_STREAMS.items():
            if clock not in channels:
                continue
            t = channels[clock]
            keep = (t >= lo - 1e-9) & (t < hi - 1e-9)
            if int(keep.sum()) < 2:
                raise DataValidationError(source, f"segment {k} ({lo:g}-{hi:g} s) holds {int(keep.sum())} sample(s) of '{clock}': "
                                                  "raise importer.settings.segment_s", rid, "segment_s")
            seg[clock] = t[keep] - lo
            for name in streams:
                if name in channels:
                    seg[name] = np.ascontiguousarray(channels[name][keep])
        out.append((f"{rid}-seg{k:02d}", seg, {**meta, "duration_s": hi - lo, "source_recording": rid, "segment": k,
                                                "segment_start_s": lo}))
    return out


def capped_frame_hw(source_hw: tuple[int, int], max_side: int | None, told: set[tuple] | None = None) -> tuple[int, int] | None:
    """The (H, W) frames of recorded size ``source_hw`` are stored at when no frame_size is set: None
    (as recorded) when the longer side is within ``max_side``, else scaled down to it with the aspect
    kept. Logged once per distinct size of an import (``told``)."""
    h, w = source_hw
    out = None
    if max_side is not None and max(h, w) > int(max_side):
        s = int(max_side) / max(h, w)
        out = (max(1, int(round(h * s))), max(1, int(round(w * s))))
    if told is not None and (source_hw, out) not in told:
        told.add((source_hw, out))
        if out is None:
            log.info("frames of %d x %d px stored at their recorded size (importer.settings.max_frame_side: %s)", h, w, max_side)
        else:
            log.info("frames of %d x %d px stored at %d x %d: the longer side capped at importer.settings.max_frame_side=%d "
                     "(frame_size: [H, W] sets a size; max_frame_side: null keeps the recorded one)", h, w, out[0], out[1], int(max_side))
    return out


def _recording(index_csv: Path, row: dict[str, str], cfg: PalpationImportConfig,
               reference: bool = False, base: Path | None = None) -> tuple[str, dict[str, np.ndarray], dict[str, Any]]:
    """One recording's channels and metadata (paths relative to ``base``, default the index's folder);
    ``reference`` (frame encoding video_ref): the frames are a zero-copy placeholder of the video's
    frame count and fitted shape (the store keeps no pixels)."""
    base, rid = (index_csv.parent if base is None else base), row["recording_id"]
    t_f, force, axes, targets = read_force(base / row["force"], cfg, rid)
    channels: dict[str, np.ndarray] = {"time": t_f - t_f[0], "force": force.astype(np.float32)}
    durations = {"force": _duration(t_f)}
    meta: dict[str, Any] = {}
    if row.get("imu"):
        t_i, left, right = read_imu(base / row["imu"], cfg, rid, targets)
        channels.update({"imu_time": t_i - t_i[0], "imu_left": left, "imu_right": right})
        durations["imu"] = _duration(t_i)
    if row.get("kinematics"):
        t_k, kin, names = read_kinematics(base / row["kinematics"], cfg, rid, targets)
        channels.update({"kin_time": t_k - t_k[0], "kinematics": kin})
        durations["kinematics"] = _duration(t_k)
        meta["kinematics_columns"] = " ".join(names)
    if row.get("video"):
        frames = (reference_frames(base / row["video"], cfg.frame_hw, rid) if reference
                  else read_video(base / row["video"], cfg.frame_hw, rid, cfg.frame_exclude))
        if row.get("frame_times"):
            ft = read_frame_times(base / row["frame_times"], cfg, rid)
            if len(ft) != len(frames):
                raise DataValidationError(str(base / row["frame_times"]), f"{len(ft)} timestamps for {len(frames)} frames", rid, "frame_times")
        else:
            ft = np.arange(len(frames)) / cfg.video_rate_hz
        channels.update({"frame_time": ft - ft[0], "frames": frames})
        durations["video"] = _duration(ft)
        meta["frame_size"] = f"{frames.shape[1]}x{frames.shape[2]}"
    spread = max(durations.values()) - min(durations.values())
    if spread > cfg.duration_tolerance_s:
        raise DataValidationError(str(index_csv), f"stream durations differ by {spread:.2f} s > {cfg.duration_tolerance_s} s: "
                                                  + ", ".join(f"{k} {v:.2f} s" for k, v in durations.items())
                                                  + " (check importer.settings.time_units and the rates)", rid, "duration")
    ym = row.get("youngs_modulus_kpa", "")
    try:
        modulus = float(ym) if ym not in ("", None) else float("nan")
    except ValueError:
        raise DataValidationError(str(index_csv), f"youngs_modulus_kpa {ym!r} is not a number", rid, "youngs_modulus_kpa") from None
    meta.update({k: row[k] for k in row.get("_fields", []) if k not in PALPATION_SCHEMA.manifest_columns})
    meta.update({"operator": row["operator"], "tissue": row["tissue"], "task": row["task"], "youngs_modulus_kpa": modulus,
                 "force_axes": axes, "has_video": "frames" in channels, "has_imu": "imu_left" in channels,
                 "has_kinematics": "kinematics" in channels, "source": str(index_csv), "duration_s": min(durations.values())})
    return rid, channels, meta


def same_kinematics_columns(kin: np.ndarray, names: list[str], reference: tuple[list[str], Path], path: Path,
                            rec_id: str) -> tuple[np.ndarray, str]:
    """(T, K) kinematics in the column order of the store's first recording (``reference``: its
    names and file), and the names as the manifest keeps them. The same columns in another order are
    reordered (logged); other columns are refused, naming both files and the columns that differ."""
    ref_names, ref_path = reference
    if names == ref_names:
        return kin, " ".join(names)
    if sorted(names) != sorted(ref_names):
        only_here, only_there = sorted(set(names) - set(ref_names)), sorted(set(ref_names) - set(names))
        raise DataValidationError(str(path), f"kinematics columns {names} differ from those of '{ref_path}' {ref_names} "
                                             f"(only here: {only_here}; only there: {only_there}): one store holds one set of kinematics "
                                             "channels; choose them with importer.settings.kinematics_columns.channels=[...]", rec_id, "kinematics")
    log.info("recording %s: kinematics columns of %s reordered to those of %s (%s)", rec_id, path, ref_path, " ".join(ref_names))
    order = [names.index(n) for n in ref_names]
    return np.ascontiguousarray(kin[:, order]), " ".join(ref_names)


def video_source(path: Path, hw: tuple[int, int] | None, rec_id: str) -> VideoSource:
    """The reference a ``video_ref`` store keeps to a recording's video file (a folder of images is refused)."""
    if path.is_dir():
        raise DataValidationError(str(path), "frame_encoding video_ref refers to a video file, this is a folder of images: "
                                             "use importer.settings.frame_encoding=raw, png or jpeg", rec_id, "video")
    if not path.exists():
        raise DataValidationError(str(path), "video file does not exist", rec_id, "video")
    return VideoSource.of(path, hw)


def import_from_config(cfg: DictConfig) -> Path:
    """The import of ``python -m datasets.import_recordings`` (``cfg.importer``: files = the index CSV
    or a list of globs of index CSVs, exclude, out, settings)."""
    files = as_patterns(cfg.importer.files)
    indexes = select_files(files, cfg.importer.get("exclude")) if any(ch in "".join(files) for ch in "*?[") or len(files) > 1 else [Path(files[0])]
    return import_palpation(indexes, cfg.importer.out, PalpationImportConfig.from_config(cfg.importer.settings))
