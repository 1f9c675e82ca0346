"""Importer of real palpation recordings: a video file (anything OpenCV reads) or a folder of frames,
IMU and force CSVs, and each recording's metadata, listed in an index CSV.

Index columns: recording_id, operator, tissue, task, and optionally youngs_modulus_kpa (empty: not
measured), video (a video file or a folder of images), frame_times (a CSV with one timestamp per
frame; otherwise frames are aligned by index at ``video_rate_hz``), imu (CSV: time + 9 channels per
instrument) and force (CSV: named columns time, fx, fy, fz, or a headerless single column of Fz at
``force_rate_hz``). Paths are relative to the index file. A lab may lack a stream: the manifest
records what is present (has_video, has_imu, force_axes, the modulus as NaN) and a model that needs
an absent input refuses to run on it.

Streams are aligned at their start times (as the paper does); durations that differ by more than
``duration_tolerance_s`` are an error. Nothing is written unless every recording passes.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from datasets.palpation.schema import IMU_CHANNELS, PALPATION_SCHEMA
from datasets.store.errors import DataValidationError
from datasets.store.tabular import DelimitedTable
from datasets.store.writer import StoreWriter

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


@dataclass
class PalpationImportConfig:
    frame_size: int = 64                   # frames are resized to frame_size x frame_size at import
    video_rate_hz: float = 30.0            # frame rate when frames are aligned by index
    force_rate_hz: float = 1000.0          # rate of a headerless single-column force file
    imu_rate_hz: float = 500.0             # rate of an IMU file without a time column
    duration_tolerance_s: float = 0.5
    force_scale: float = 1.0               # multiply to get N
    imu_columns: dict[str, list[Any]] = field(default_factory=lambda: {
        "left": [f"left_{c}" for c in IMU_CHANNELS], "right": [f"right_{c}" for c in IMU_CHANNELS]})
    force_columns: dict[str, Any] = field(default_factory=lambda: {"time": "time", "fx": "fx", "fy": "fy", "fz": "fz"})

    @classmethod
    def from_config(cls, cfg) -> "PalpationImportConfig":
        from omegaconf import DictConfig, OmegaConf

        data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
        return cls(**data)


def read_video(path: Path, size: int, rec_id: str) -> np.ndarray:
    """(T, size, size, 3) uint8 RGB from a video file or a folder of images (sorted by name)."""
    import cv2

    frames = []
    if path.is_dir():
        files = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
        if not files:
            raise DataValidationError(str(path), f"folder has no image files ({', '.join(IMAGE_SUFFIXES)})", rec_id, "video")
        for f in files:
            img = cv2.imread(str(f), cv2.IMREAD_COLOR)
            if img is None:
                raise DataValidationError(str(f), "unreadable image", rec_id, "video")
            frames.append(cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA)[..., ::-1])
    else:
        if not path.exists():
            raise DataValidationError(str(path), "video file does not exist", rec_id, "video")
        cap = cv2.VideoCapture(str(path))
        try:
            if not cap.isOpened():
                raise DataValidationError(str(path), "OpenCV cannot open this video", rec_id, "video")
            while True:
                ok, img = cap.read()
                if not ok:
                    break
                frames.append(cv2.resize(img, (size, size), interpolation=cv2.INTER_AREA)[..., ::-1])
        finally:
            cap.release()
        if not frames:
            raise DataValidationError(str(path), "no frame could be decoded (unreadable or empty video)", rec_id, "video")
    return np.ascontiguousarray(np.stack(frames), dtype=np.uint8)


def read_force(path: Path, cfg: PalpationImportConfig, rec_id: str) -> tuple[np.ndarray, np.ndarray, int]:
    """(time (T,), force (T, 3) with NaN-free zeros for absent axes, number of axes present)."""
    first = path.read_text().splitlines()[0] if path.exists() else ""
    if not path.exists():
        raise DataValidationError(str(path), "force file does not exist", rec_id, "force")
    try:
        float(first.split(",")[0])
        header = False
    except ValueError:
        header = True
    table = DelimitedTable(path, rec_id, ",", header)
    if not header:
        fz = table.numeric(0, "fz") * cfg.force_scale
        t = np.arange(len(fz)) / cfg.force_rate_hz
        force = np.zeros((len(fz), 3))
        force[:, 2] = fz
        return t, force, 1
    cols = cfg.force_columns
    t = table.time_seconds(cols["time"]) if table.has(cols["time"]) else np.arange(len(table)) / cfg.force_rate_hz
    present = [a for a in ("fx", "fy", "fz") if table.has(cols[a])]
    if "fz" not in present:
        raise DataValidationError(str(path), f"no Fz column {cols['fz']!r}; columns: {list(table.table.columns)}", rec_id, str(cols["fz"]))
    force = np.zeros((len(table), 3))
    for a in present:
        force[:, ("fx", "fy", "fz").index(a)] = table.numeric(cols[a], a) * cfg.force_scale
    return t, force, 3 if len(present) == 3 else 1


def read_imu(path: Path, cfg: PalpationImportConfig, rec_id: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    table = DelimitedTable(path, rec_id, ",", True)
    t = table.time_seconds("time") if table.has("time") else np.arange(len(table)) / cfg.imu_rate_hz
    sides = []
    for side in ("left", "right"):
        cols = cfg.imu_columns[side]
        if len(cols) != 9:
            raise DataValidationError(str(path), f"imu_columns.{side} needs 9 columns, got {len(cols)}", rec_id, side)
        sides.append(np.stack([table.numeric(c, f"imu {side}") for c in cols], axis=1).astype(np.float32))
    return t, sides[0], sides[1]


def _duration(t: np.ndarray) -> float:
    return float(t[-1] - t[0] + (np.median(np.diff(t)) if len(t) > 1 else 0.0))


def import_palpation(index_csv: str | Path, out_path: str | Path, cfg: PalpationImportConfig) -> Path:
    """Import every recording listed in ``index_csv`` into one store."""
    index_csv = Path(index_csv)
    if not index_csv.exists():
        raise DataValidationError(str(index_csv), "index file does not exist")
    index = pd.read_csv(index_csv, dtype=str, keep_default_na=False)
    for col in ("recording_id", "operator", "tissue", "task", "force"):
        if col not in index.columns:
            raise DataValidationError(str(index_csv), f"index has no column '{col}'; columns: {list(index.columns)}", field=col)
    base = index_csv.parent
    with StoreWriter(out_path, PALPATION_SCHEMA) as writer:
        for i, row in index.iterrows():
            rid = row["recording_id"] or f"line{i + 2}"
            t_f, force, axes = read_force(base / row["force"], cfg, rid)
            channels: dict[str, np.ndarray] = {"time": t_f - t_f[0], "force": force.astype(np.float32)}
            durations = {"force": _duration(t_f)}
            if row.get("imu"):
                t_i, left, right = read_imu(base / row["imu"], cfg, rid)
                channels.update({"imu_time": t_i - t_i[0], "imu_left": left, "imu_right": right})
                durations["imu"] = _duration(t_i)
            if row.get("video"):
                frames = read_video(base / row["video"], cfg.frame_size, rid)
                if row.get("frame_times"):
                    ft = DelimitedTable(base / row["frame_times"], rid, ",", False).numeric(0, "frame time")
                    if len(ft) != len(frames):
                        raise DataValidationError(str(base / row["frame_times"]), f"{len(ft)} timestamps for {len(frames)} frames", rid, "frame_times")
                else:
                    ft = np.arange(len(frames)) / cfg.video_rate_hz
                channels.update({"frame_time": ft - ft[0], "frames": frames})
                durations["video"] = _duration(ft)
            spread = max(durations.values()) - min(durations.values())
            if spread > cfg.duration_tolerance_s:
                raise DataValidationError(str(index_csv), f"stream durations differ by {spread:.2f} s > {cfg.duration_tolerance_s} s: "
                                                          + ", ".join(f"{k} {v:.2f} s" for k, v in durations.items()), rid, "duration")
            ym = row.get("youngs_modulus_kpa", "")
            meta = {"operator": row["operator"], "tissue": row["tissue"], "task": row["task"],
                    "youngs_modulus_kpa": float(ym) if ym not in ("", None) else float("nan"), "force_axes": axes,
                    "has_video": "frames" in channels, "has_imu": "imu_left" in channels, "source": str(index_csv),
                    "duration_s": min(durations.values())}
            writer.add(rid, channels, meta)
    return Path(out_path)


def import_from_config(cfg: DictConfig) -> Path:
    """The import of ``python -m datasets.import_recordings`` (``cfg.importer``: files = the index CSV, out, settings)."""
    return import_palpation(str(cfg.importer.files), cfg.importer.out, PalpationImportConfig.from_config(cfg.importer.settings))
