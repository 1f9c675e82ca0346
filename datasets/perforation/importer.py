"""Importer of real perforation demonstrations: delimited text or HDF5, one file per demonstration.

Each file holds time, tip force and the pushing depth (or another displacement such as a jaw angle),
optionally the robot's velocity and a perforation marker. Columns (text: names, or 0-based indices
without a header; HDF5: dataset paths), units and scale factors come from the config
(``conf/importer/perforation.yaml``); operator and demonstration number from the file name.

The perforation instant comes from the ``perforation`` column when it is mapped (the first non-zero
sample is the first one after the tear) and is otherwise detected from the force drop; the manifest
records which (``perforation_source``: column | detected). Nothing is written unless every file
passes.
"""

from __future__ import annotations

import glob
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from omegaconf import DictConfig
from scipy.ndimage import median_filter

from datasets.perforation.schema import PERFORATION_SCHEMA
from datasets.store.errors import DataValidationError
from datasets.store.tabular import TIME_SCALE, DelimitedTable
from datasets.store.writer import StoreWriter


@dataclass
class DropDetection:
    """Perforation = the peak before the largest force drop of at least ``drop_fraction`` of the
    peak within ``window_ms``, on the force median-filtered over ``median_samples``."""

    drop_fraction: float = 0.5
    window_ms: float = 20.0
    min_peak_N: float = 0.5
    median_samples: int = 5


@dataclass
class PerforationImportConfig:
    """How to read one demonstration. ``columns`` maps roles (time, force, depth, [velocity],
    [perforation]) to column names / indices (text) or dataset paths (hdf5)."""

    columns: dict[str, Any]
    format: str = "text"          # text | hdf5
    delimiter: str = ","
    header: bool = True
    time_format: str = "s"        # s | ms | us, or a strftime pattern (text only)
    force_scale: float = 1.0      # multiply to get N
    depth_scale: float = 1.0      # multiply to get the displacement unit below
    depth_unit: str = "mm"
    velocity_scale: float = 1.0   # multiply to get depth_unit per second
    filename_pattern: str = r"(?P<operator>[^_]+)_(?P<demonstration>\d+)"
    defaults: dict[str, Any] = field(default_factory=lambda: {"operator": "O1"})
    detection: DropDetection = field(default_factory=DropDetection)

    @classmethod
    def from_config(cls, cfg) -> "PerforationImportConfig":
        from omegaconf import DictConfig, OmegaConf

        data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
        data["detection"] = DropDetection(**(data.get("detection") or {}))
        return cls(**data)


def detect_perforation(force_N: np.ndarray, sample_rate_hz: float, det: DropDetection) -> tuple[int, float] | None:
    """(perforation_index, f_p) from the force drop, or None when no drop qualifies.
    perforation_index is the first sample after the peak; f_p the (median-filtered) peak force."""
    f = median_filter(np.asarray(force_N, dtype=float), size=max(1, int(det.median_samples)), mode="nearest")
    w = max(1, int(round(det.window_ms * sample_rate_hz / 1000)))
    n = len(f)
    if n < 2:
        return None
    # lowest force in the next w samples after each sample
    pad = np.concatenate([f[1:], np.full(w, np.inf)])
    ahead = np.lib.stride_tricks.sliding_window_view(pad, w)[:n].min(axis=1)
    drop = f - ahead
    ok = (f >= det.min_peak_N) & (drop >= det.drop_fraction * f) & np.isfinite(ahead)
    if not ok.any():
        return None
    i = int(np.argmax(np.where(ok, drop, -np.inf)))
    lo = max(0, i - w)
    peak_med = lo + int(np.argmax(f[lo : i + 1]))
    # the median filter rounds the edge off: the instant is the raw maximum next to the filtered peak
    m = max(1, int(det.median_samples))
    raw = np.asarray(force_N, dtype=float)
    a, b = max(0, peak_med - m), min(n, peak_med + m + 1)
    peak = a + int(np.argmax(raw[a:b]))
    return peak + 1, float(f[peak_med])


def _read_hdf5(path: Path, cfg: PerforationImportConfig, rec_id: str) -> dict[str, np.ndarray]:
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        raise DataValidationError(str(path), f"not a readable HDF5 file: {exc}", rec_id) from exc
    out = {}
    with h5:
        for role, ref in cfg.columns.items():
            if ref is None:
                continue
            if str(ref) not in h5:
                raise DataValidationError(str(path), f"dataset {ref!r} for '{role}' not found; datasets: {sorted(h5.keys())}", rec_id, str(ref))
            arr = np.asarray(h5[str(ref)][()], dtype=float).reshape(-1)
            bad = ~np.isfinite(arr)
            if bad.any():
                raise DataValidationError(str(path), f"sample {int(np.argmax(bad))}: value {arr[bad][0]} is not finite", rec_id, str(ref))
            out[role] = arr
    if "time" in out:
        t = out["time"] * TIME_SCALE.get(cfg.time_format, 1.0)
        steps = np.diff(t)
        if (steps <= 0).any():
            i = int(np.argmax(steps <= 0)) + 1
            raise DataValidationError(str(path), f"sample {i}: timestamps not strictly increasing", rec_id, str(cfg.columns["time"]))
        out["time"] = t - t[0]
    return out


def _read_text(path: Path, cfg: PerforationImportConfig, rec_id: str) -> dict[str, np.ndarray]:
    table = DelimitedTable(path, rec_id, cfg.delimiter, cfg.header)
    out = {"time": table.time_seconds(cfg.columns["time"], cfg.time_format)}
    for role in ("force", "depth", "velocity", "perforation"):
        ref = cfg.columns.get(role)
        if ref is not None:
            out[role] = table.numeric(ref, role)
    return out


def read_demonstration(path: str | Path, cfg: PerforationImportConfig, rec_id: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """One file -> (store channels, manifest fields about the perforation)."""
    path = Path(path)
    for role in ("time", "force", "depth"):
        if cfg.columns.get(role) is None:
            raise DataValidationError(str(path), f"config maps no column for required role '{role}'", rec_id, role)
    if cfg.format not in ("text", "hdf5"):
        raise DataValidationError(str(path), f"unknown format {cfg.format!r}; valid: text, hdf5", rec_id, "format")
    raw = _read_text(path, cfg, rec_id) if cfg.format == "text" else _read_hdf5(path, cfg, rec_id)
    n = len(raw["time"])
    for role, arr in raw.items():
        if len(arr) != n:
            raise DataValidationError(str(path), f"'{role}' has {len(arr)} samples, time has {n}", rec_id, str(cfg.columns[role]))
    if n < 2:
        raise DataValidationError(str(path), "fewer than 2 samples", rec_id)
    rate = float(1.0 / np.median(np.diff(raw["time"])))
    channels = {
        "time": raw["time"],
        "force": (raw["force"] * cfg.force_scale).astype(np.float32),
        "depth": raw["depth"] * cfg.depth_scale,
    }
    if "velocity" in raw:
        channels["velocity"] = (raw["velocity"] * cfg.velocity_scale).astype(np.float32)
    if "perforation" in raw:
        marked = np.flatnonzero(raw["perforation"] != 0)
        if len(marked) == 0:
            raise DataValidationError(str(path), "perforation column has no non-zero sample", rec_id, str(cfg.columns["perforation"]))
        index = int(marked[0])
        if index == 0:
            raise DataValidationError(str(path), "perforation marked at the first sample: nothing before it", rec_id, str(cfg.columns["perforation"]))
        lo = max(0, index - max(1, int(round(cfg.detection.window_ms * rate / 1000))))
        f_p, source = float(np.max(channels["force"][lo:index])), "column"
    else:
        found = detect_perforation(channels["force"], rate, cfg.detection)
        if found is None:
            d = cfg.detection
            raise DataValidationError(
                str(path), f"no perforation found: no force drop of {d.drop_fraction:.0%} of a peak >= {d.min_peak_N} N within {d.window_ms} ms "
                "(map a 'perforation' column or adjust importer.detection)", rec_id, str(cfg.columns["force"]),
            )
        index, f_p = found
        source = "detected"
    if not f_p > 0:
        raise DataValidationError(str(path), f"force at perforation is {f_p} N (must be positive)", rec_id, str(cfg.columns["force"]))
    meta = {"f_p": f_p, "perforation_index": index, "perforation_source": source, "sample_rate_hz": round(rate, 3),
            "depth_unit": cfg.depth_unit, "duration_s": float(channels["time"][-1])}
    return channels, meta


def import_demonstrations(pattern: str | list[str], out_path: str | Path, cfg: PerforationImportConfig) -> Path:
    """Import every file matching ``pattern`` (a glob or a list of paths) into one store."""
    files = sorted(glob.glob(pattern)) if isinstance(pattern, str) else [str(p) for p in pattern]
    if not files:
        raise DataValidationError(str(pattern), "no files match")
    regex = re.compile(cfg.filename_pattern)
    with StoreWriter(out_path, PERFORATION_SCHEMA) as writer:
        for f in files:
            m = regex.search(Path(f).stem)
            if m is None:
                raise DataValidationError(f, f"file name does not match filename_pattern {cfg.filename_pattern!r}", field="filename")
            meta: dict[str, Any] = dict(cfg.defaults)
            meta.update({k: v for k, v in m.groupdict().items() if v is not None})
            meta["demonstration"] = int(meta.get("demonstration", 0))
            rec_id = f"{meta['operator']}-D{meta['demonstration']:03d}"
            channels, info = read_demonstration(f, cfg, rec_id)
            meta.update(info)
            meta["source"] = f
            writer.add(rec_id, channels, meta, rates={k: info["sample_rate_hz"] for k in channels})
    return Path(out_path)


def import_from_config(cfg: DictConfig) -> Path:
    """The import of ``python -m datasets.import_recordings`` (``cfg.importer``: files, out, settings)."""
    return import_demonstrations(str(cfg.importer.files), cfg.importer.out, PerforationImportConfig.from_config(cfg.importer.settings))
