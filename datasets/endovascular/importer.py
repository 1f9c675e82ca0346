"""Importer of real endovascular recordings: per recording a camera video (anything OpenCV reads) or
a folder of frames, an action log CSV (the master device's actions) and a force CSV (the slave's
force sensor, with the operator's force-mode labels), listed with their metadata in an index CSV.

Index columns: recording_id, phantom, phantom_kind, phantom_index, case, style (the operator),
frames, actions, force; optional success (default true). Paths are relative to the index file.
Action log: columns ``time`` (s from the start, ``time_format``) and ``action`` (label 0..4, or the
action name, see datasets/endovascular/actions.py). Force: ``time``, ``force`` (``force_scale`` to N)
and ``mode`` (0 normal / 1 abnormal); column names in ``action_columns`` / ``force_columns``.
Frames: one per action (then taken in order) or a video at ``video_rate_hz`` (then the last frame at or
before each action's time). Each frame is turned grey and, with ``preprocess: canny``, taken through the
simulator's preprocessing (datasets/endovascular/render.py): resized to ``raw_scale`` x ``frame_hw``, Canny
contours there, the centre line and the target circle drawn, then max-pooled to ``frame_hw`` (Canny at
the stored size would thin and lose the contours the network was trained on). The geometry comes from the
index, in the source frame's pixels (a fixed camera): ``target_x_px``, ``target_y_px``,
``target_radius_px`` and ``centreline`` (a CSV of the centre line from the start to the target, columns
``x_px``, ``y_px``); a recording without them is refused, naming the column (``preprocess: grey`` needs
none). Force: the network reads 50-sample windows at ``force_rate_hz`` (90 Hz); a log at another steady
rate is resampled to it (force linearly, mode as the last label at or before each sample), one with
irregular timing (a sample interval off the median by more than 25 %) is refused. Nothing is written
unless every recording passes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pandas as pd
from omegaconf import DictConfig, OmegaConf

from core.errors import ConfigError, DataValidationError
from datasets.endovascular.actions import ACTION_NAMES, N_ACTIONS
from datasets.endovascular.render import contours_with_centreline, draw_target, max_pool
from datasets.endovascular.schema import ENDOVASCULAR_SCHEMA
from datasets.store.files import read_index, unique_ids
from datasets.store.frames import FrameEncoding, decode_source_frames
from datasets.store.tabular import DelimitedTable, TextFormat
from datasets.store.writer import StoreWriter

INDEX_COLUMNS = ("recording_id", "phantom", "phantom_kind", "phantom_index", "case", "style", "frames", "actions", "force")
GEOMETRY_COLUMNS = ("target_x_px", "target_y_px", "target_radius_px", "centreline")   # required with preprocess: canny


@dataclass
class EndovascularImportConfig:
    frame_hw: tuple[int, int] = (64, 64)
    preprocess: str = "canny"                    # canny | grey
    canny: tuple[int, int] = (40, 110)
    raw_scale: int = 4                           # Canny at raw_scale x frame_hw, then max-pooled (the simulator's render.raw_scale)
    force_rate_hz: float = 90.0                  # the force-mode network's sample rate (dataset.physics.sample_hz)
    video_rate_hz: float = 30.0
    time_format: str = "s"
    force_scale: float = 1.0
    action_columns: dict[str, Any] = field(default_factory=lambda: {"time": "time", "action": "action"})
    force_columns: dict[str, Any] = field(default_factory=lambda: {"time": "time", "force": "force", "mode": "mode"})
    text: dict[str, Any] = field(default_factory=dict)
    frame_encoding: dict[str, Any] = field(default_factory=lambda: {"kind": "png"})

    @classmethod
    def from_config(cls, cfg) -> "EndovascularImportConfig":
        data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
        for k in ("frame_hw", "canny"):
            if k in data:
                data[k] = tuple(int(v) for v in data[k])
        if int(data.get("raw_scale", 4)) < 1:
            raise ConfigError(f"importer.settings.raw_scale must be >= 1, got {data['raw_scale']}")
        if data.get("preprocess", "canny") not in ("canny", "grey"):
            raise ConfigError(f"importer.settings.preprocess must be canny or grey, got {data['preprocess']!r}")
        return cls(**data)


@dataclass(frozen=True)
class FrameGeometry:
    """The target area and the start -> target centre line in the source frame's pixels (fixed camera)."""

    target_xy: tuple[float, float]
    target_radius: float
    centreline: np.ndarray   # (n, 2) x, y px


def _frame(img: np.ndarray, cfg: EndovascularImportConfig, geometry: FrameGeometry | None) -> np.ndarray:
    """A source frame -> the stored (H, W) uint8: grey resized, or the simulator's contour preprocessing."""
    grey = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else img
    H, W = cfg.frame_hw
    if cfg.preprocess != "canny":
        return cv2.resize(grey, (W, H), interpolation=cv2.INTER_AREA)
    s = int(cfg.raw_scale)
    sy, sx = H * s / grey.shape[0], W * s / grey.shape[1]
    raw = cv2.resize(grey, (W * s, H * s), interpolation=cv2.INTER_AREA) if (grey.shape[0], grey.shape[1]) != (H * s, W * s) else grey
    line = np.round(geometry.centreline * np.array([sx, sy])).astype(np.int32)
    out = contours_with_centreline(raw, cfg.canny, line, s)
    draw_target(out, np.round(np.array(geometry.target_xy) * np.array([sx, sy])).astype(int), geometry.target_radius * (sx + sy) / 2, s)
    return max_pool(out, s, (H, W))


def _geometry(row: pd.Series, base: Path, index_csv: Path, rid: str) -> FrameGeometry:
    """The recording's target and centre line from its index row (refused, naming the column, when missing)."""
    for col in GEOMETRY_COLUMNS:
        if col not in row.index or pd.isna(row[col]) or str(row[col]).strip() == "":
            raise DataValidationError(str(index_csv), f"no '{col}': the contour preprocessing draws the target and the centre line "
                                      "as the network was trained with them (give target_x_px, target_y_px, target_radius_px and "
                                      "a centreline CSV, or importer.settings.preprocess=grey)", rid, col)
    try:
        target = (float(row["target_x_px"]), float(row["target_y_px"]))
        radius = float(row["target_radius_px"])
    except ValueError as e:
        raise DataValidationError(str(index_csv), f"target columns must be numbers: {e}", rid, "target_x_px") from None
    path = base / str(row["centreline"])
    table = DelimitedTable(path, rid)
    xs, ys = table.numeric("x_px", "centre line x"), table.numeric("y_px", "centre line y")
    if len(xs) < 2:
        raise DataValidationError(str(path), "the centre line needs at least 2 points", rid, "x_px")
    return FrameGeometry(target, radius, np.stack([xs, ys], 1))


def _force_at_rate(t: np.ndarray, force: np.ndarray, mode: np.ndarray, rate_hz: float, path: Path, rid: str
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(time, force, mode) at ``rate_hz``: as logged when the log already is, else resampled (force linearly,
    mode the last label at or before each sample); irregular timing is refused."""
    dt = np.diff(t)
    med = float(np.median(dt))
    if np.any(np.abs(dt - med) > 0.25 * med):
        k = int(np.argmax(np.abs(dt - med)))
        raise DataValidationError(str(path), f"irregular force timing: interval {dt[k]:.4g} s at line {k + 3} against the median "
                                  f"{med:.4g} s (the force-mode network needs a steady rate)", rid, "time")
    if abs(1.0 / med - rate_hz) <= 0.01 * rate_hz:
        return t, force, mode
    grid = t[0] + np.arange(int(np.floor((t[-1] - t[0]) * rate_hz + 1e-9)) + 1) / rate_hz
    idx = np.searchsorted(t, grid + 1e-12, side="right") - 1
    return grid, np.interp(grid, t, force), mode[np.clip(idx, 0, len(mode) - 1)]


def _labels(values: pd.Series, path: Path, rid: str) -> np.ndarray:
    out = []
    for k, v in enumerate(values.astype(str).str.strip()):
        if v in ACTION_NAMES:
            out.append(ACTION_NAMES.index(v))
            continue
        try:
            a = int(float(v))
        except ValueError:
            raise DataValidationError(str(path), f"line {k + 2}: action {v!r} is neither 0..{N_ACTIONS - 1} nor one of {ACTION_NAMES}",
                                      rid, "action") from None
        if not 0 <= a < N_ACTIONS:
            raise DataValidationError(str(path), f"line {k + 2}: action {a} outside 0..{N_ACTIONS - 1}", rid, "action")
        out.append(a)
    return np.asarray(out, np.int64)


def import_endovascular(index_csv: str | Path, out_path: str | Path, cfg: EndovascularImportConfig) -> Path:
    """Import every recording listed in ``index_csv`` into one store."""
    index_csv = Path(index_csv)
    index = read_index(index_csv, INDEX_COLUMNS)
    unique_ids((r["recording_id"], f"{index_csv}:line {i + 2}") for i, r in index.iterrows())
    fmt = TextFormat.from_config(cfg.text)
    base = index_csv.parent
    with StoreWriter(out_path, ENDOVASCULAR_SCHEMA, frame_encoding=FrameEncoding.from_config(cfg.frame_encoding)) as writer:
        for _, row in index.iterrows():
            rid = row["recording_id"]
            apath, fpath = base / row["actions"], base / row["force"]
            atab = DelimitedTable(apath, rid, fmt=fmt)
            t_act = atab.time_seconds(cfg.action_columns["time"], cfg.time_format)
            _, act_col = atab.column(cfg.action_columns["action"], "action")
            actions = _labels(act_col, apath, rid)
            if len(t_act) == 0 or np.any(np.diff(t_act) < 0):
                raise DataValidationError(str(apath), "action times must be non-empty and non-decreasing", rid, "time")
            ftab = DelimitedTable(fpath, rid, fmt=fmt)
            t_force = ftab.time_seconds(cfg.force_columns["time"], cfg.time_format)
            force = ftab.numeric(cfg.force_columns["force"], "force") * cfg.force_scale
            mode = ftab.numeric(cfg.force_columns["mode"], "force mode")
            if not np.isin(mode, (0, 1)).all():
                raise DataValidationError(str(fpath), "force mode labels must be 0 (normal) or 1 (abnormal)", rid, "mode")
            if len(t_force) < 2 or np.any(np.diff(t_force) <= 0):
                raise DataValidationError(str(fpath), "force time is not strictly increasing", rid, "time")
            t_force, force, mode = _force_at_rate(t_force, force, mode, float(cfg.force_rate_hz), fpath, rid)
            geometry = _geometry(row, base, index_csv, rid) if cfg.preprocess == "canny" else None
            raw = decode_source_frames(base / row["frames"], rid, lambda img, geometry=geometry: _frame(img, cfg, geometry))
            if len(raw) == len(actions):
                frames = np.stack(raw)
            else:
                idx = np.floor(t_act * cfg.video_rate_hz + 1e-9).astype(int)
                if idx.max() >= len(raw):
                    raise DataValidationError(str(base / row["frames"]), f"{len(raw)} frames at {cfg.video_rate_hz:g} Hz end before the "
                                              f"last action at {t_act[-1]:.2f} s", rid, "frames")
                frames = np.stack([raw[k] for k in idx])
            try:
                pidx = int(row["phantom_index"])
            except ValueError:
                raise DataValidationError(str(index_csv), f"phantom_index {row['phantom_index']!r} is not an integer", rid, "phantom_index") from None
            success = str(row.get("success", "true") or "true").strip().lower() in ("1", "true", "yes")
            meta = {"recording": rid, "phantom": row["phantom"], "phantom_kind": row["phantom_kind"], "phantom_index": pidx,
                    "case": row["case"], "style": row["style"], "success": success,
                    "duration_s": float(max(t_force[-1], t_act[-1]) - min(t_force[0], t_act[0])),
                    "abnormal_fraction": float(mode.mean()), "source": str(index_csv)}
            channels = {"frames": frames.astype(np.uint8), "action": actions, "step_time_s": t_act.astype(np.float64),
                        "force": force.astype(np.float32), "force_mode": mode.astype(np.int8), "force_time_s": t_force.astype(np.float64)}
            writer.add(rid, channels, meta)
    return Path(out_path)


def import_from_config(cfg: DictConfig) -> Path:
    """The import of ``python -m datasets.import_recordings`` (``cfg.importer``: files = the index CSV, out, settings)."""
    return import_endovascular(str(cfg.importer.files), cfg.importer.out, EndovascularImportConfig.from_config(cfg.importer.settings))
