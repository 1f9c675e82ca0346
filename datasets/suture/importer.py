"""Importer of real suture recordings: per sequence a video file (anything OpenCV reads) or a folder
of frames, a force CSV (the load cell) and a tool-pose CSV (the robot), listed with their metadata
in an index CSV.

Index columns: recording_id, skin, condition, view_deg, video, force, pose, and optionally
sequence (the physical pull; two cameras filming one pull share it; default: the recording id),
target_n, youngs_modulus_kpa (default: the paper's value of the skin when it names Skin1 / Skin2),
frame_times (a CSV with one timestamp per frame, in ``frame_time_format`` (default ``time_format``),
converted to seconds and re-zeroed at the first frame like the force and pose clocks; otherwise
frames are at ``video_rate_hz``).
Force: columns ``time`` and ``force`` (names in ``force_columns``); pose: ``time``, ``x``, ``y``,
``z`` in mm (``pose_columns``; ``pose_scale`` to mm). Paths are relative to the index file. Text is
read by the shared importer (``TextFormat``: delimiter, comments, header), so a lab's own layout is
a setting. Each stream is timed from its first sample (streams aligned at their starts, as the paper
records them synchronised); force and pose are interpolated linearly onto the frame clock; a frame outside either
stream's time span is an error (``time_tolerance_s`` beyond its ends is allowed and clamped).
Frames are resized to ``frame_hw`` and stored with ``frame_encoding`` (JPEG by default). Nothing is
written unless every recording passes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from core.errors import DataValidationError
from datasets.store.files import read_index, unique_ids
from datasets.store.frames import FrameEncoding, decode_source_frames
from datasets.store.tabular import DelimitedTable, TextFormat
from datasets.store.writer import StoreWriter
from datasets.suture.schema import SKINS, SUTURE_SCHEMA

INDEX_COLUMNS = ("recording_id", "skin", "condition", "view_deg", "video", "force", "pose")


@dataclass
class SutureImportConfig:
    frame_hw: tuple[int, int] = (240, 320)      # frames are resized to (H, W) at import (the paper: 240 x 320)
    video_rate_hz: float = 60.0                 # frame rate when no frame_times file is given
    time_format: str = "s"                      # unit of the time columns: s | ms | us (or a strftime pattern)
    frame_time_format: str | None = None        # unit of the frame_times files (None: time_format)
    time_tolerance_s: float = 0.05              # frames may lie this far outside a stream's span
    force_scale: float = 1.0                    # factor to N
    pose_scale: float = 1.0                     # factor to mm
    force_columns: dict[str, Any] = field(default_factory=lambda: {"time": "time", "force": "force"})
    pose_columns: dict[str, Any] = field(default_factory=lambda: {"time": "time", "x": "x", "y": "y", "z": "z"})
    text: dict[str, Any] = field(default_factory=dict)   # TextFormat of the force / pose files
    frame_encoding: dict[str, Any] = field(default_factory=lambda: {"kind": "jpeg", "quality": 95})

    @classmethod
    def from_config(cls, cfg) -> "SutureImportConfig":
        data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
        if "frame_hw" in data:
            data["frame_hw"] = tuple(int(v) for v in data["frame_hw"])
        return cls(**data)


def read_frames(path: Path, hw: tuple[int, int], rec_id: str) -> np.ndarray:
    """(T, H, W, 3) uint8 RGB from a video file or a folder of images (sorted by name)."""
    import cv2

    def fit(img: np.ndarray) -> np.ndarray:
        return cv2.resize(img, (hw[1], hw[0]), interpolation=cv2.INTER_AREA)[..., ::-1]

    frames = decode_source_frames(path, rec_id, fit)
    return np.ascontiguousarray(np.stack(frames), dtype=np.uint8)


def _on_clock(path: Path, t_src: np.ndarray, values: np.ndarray, t: np.ndarray, tol: float, rec_id: str, what: str) -> np.ndarray:
    """``values`` (N, ...) sampled at ``t_src`` interpolated linearly at ``t``; frames beyond the span by more than ``tol`` refused."""
    if len(t_src) < 2 or np.any(np.diff(t_src) <= 0):
        raise DataValidationError(str(path), f"{what} time is not strictly increasing", rec_id, "time")
    if t[0] < t_src[0] - tol or t[-1] > t_src[-1] + tol:
        raise DataValidationError(str(path), f"frames span {t[0]:.3f}-{t[-1]:.3f} s but the {what} covers {t_src[0]:.3f}-{t_src[-1]:.3f} s",
                                  rec_id, "time")
    tc = np.clip(t, t_src[0], t_src[-1])
    v = values.reshape(len(values), -1)
    return np.stack([np.interp(tc, t_src, v[:, k]) for k in range(v.shape[1])], 1).reshape((len(t),) + values.shape[1:])


def import_suture(index_csv: str | Path, out_path: str | Path, cfg: SutureImportConfig) -> Path:
    """Import every sequence listed in ``index_csv`` into one store."""
    index_csv = Path(index_csv)
    index = read_index(index_csv, INDEX_COLUMNS)
    unique_ids((r["recording_id"], f"{index_csv}:line {i + 2}") for i, r in index.iterrows())
    fmt = TextFormat.from_config(cfg.text)
    base = index_csv.parent
    with StoreWriter(out_path, SUTURE_SCHEMA, frame_encoding=FrameEncoding.from_config(cfg.frame_encoding)) as writer:
        for i, row in index.iterrows():
            rid = row["recording_id"] or f"line{i + 2}"
            frames = read_frames(base / row["video"], cfg.frame_hw, rid)
            if row.get("frame_times"):
                times_fmt = TextFormat(fmt.delimiter, False, fmt.comment, fmt.strip_trailing)
                # seconds from the first frame, like the force and pose clocks (each stream timed from its first sample)
                ft = DelimitedTable(base / row["frame_times"], rid, fmt=times_fmt).time_seconds(0, cfg.frame_time_format or cfg.time_format)
                if len(ft) != len(frames):
                    raise DataValidationError(str(base / row["frame_times"]), f"{len(ft)} timestamps for {len(frames)} frames", rid, "frame_times")
            else:
                ft = np.arange(len(frames)) / cfg.video_rate_hz
            fpath, ppath = base / row["force"], base / row["pose"]
            ftab, ptab = DelimitedTable(fpath, rid, fmt=fmt), DelimitedTable(ppath, rid, fmt=fmt)
            fc, pc = cfg.force_columns, cfg.pose_columns
            t_force = ftab.time_seconds(fc["time"], cfg.time_format)
            force = ftab.numeric(fc["force"], "force") * cfg.force_scale
            t_pose = ptab.time_seconds(pc["time"], cfg.time_format)
            pose = np.stack([ptab.numeric(pc[a], f"pose {a}") for a in ("x", "y", "z")], 1) * cfg.pose_scale
            force_f = _on_clock(fpath, t_force, force, ft, cfg.time_tolerance_s, rid, "force")
            pose_f = _on_clock(ppath, t_pose, pose, ft, cfg.time_tolerance_s, rid, "pose")
            skin = row["skin"]
            ym = row.get("youngs_modulus_kpa", "")
            try:
                condition, view = int(row["condition"]), int(round(float(row["view_deg"])))
            except ValueError as exc:
                raise DataValidationError(str(index_csv), f"condition / view_deg must be numbers: {exc}", rid, "view_deg") from exc
            meta = {"sequence": row.get("sequence") or rid, "skin": skin, "condition": condition, "view_deg": view,
                    "target_n": float(row["target_n"]) if row.get("target_n") else float("nan"),
                    "youngs_modulus_kpa": float(ym) if ym else float(SKINS.get(skin, float("nan"))), "source": str(index_csv)}
            channels = {"time": ft, "force": force_f.astype(np.float32), "tool_pos": pose_f.astype(np.float32), "frames": frames}
            writer.add(rid, channels, meta)
    return Path(out_path)


def import_from_config(cfg: DictConfig) -> Path:
    """The import of ``python -m datasets.import_recordings`` (``cfg.importer``: files = the index CSV, out, settings)."""
    return import_suture(str(cfg.importer.files), cfg.importer.out, SutureImportConfig.from_config(cfg.importer.settings))
