"""Importer of real scleral recordings: delimited text as FBG interrogators log it.

Each file is one trial: a time column plus either nine raw FBG wavelengths (three fibres x three
segments; segments I and II enter Eq. 5-7) or two force columns. Delimiter, header, column mapping
(names, or 0-based indices when there is no header), time format and wavelength units come from the
config (``conf/dataset/importer/scleral_text.yaml``). Metadata (user, trial, condition) comes from
the file name through a regular expression with named groups.

Nothing is written unless every file passes: the store is built through ``StoreWriter``, which
renames into place only at the end.
"""

from __future__ import annotations

import glob
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from datasets.scleral.fbg import FBGCalibration, force_from_shifts
from datasets.scleral.schema import SCLERAL_SCHEMA
from datasets.store.errors import DataValidationError
from datasets.store.tabular import DelimitedTable
from datasets.store.writer import StoreWriter

_WAVELENGTH_SCALE_TO_PM = {"pm": 1.0, "nm": 1e3}


@dataclass
class TextImportConfig:
    """How to read one interrogator text file. ``columns`` maps a role to a column name or index.

    Roles: ``time``; ``fbg`` (list of 6 or 9: segment I fibres 1-3, segment II fibres 1-3, [III]);
    or ``force`` ([Fx, Fy]). ``time_format``: 's' | 'ms' | 'us' (numbers) or a strftime pattern.
    ``reference_samples``: the first N samples (tool unloaded) give each FBG's reference wavelength
    when the file holds absolute wavelengths (``absolute_wavelengths``).
    """

    columns: dict[str, Any]
    delimiter: str = ","
    header: bool = True
    time_format: str = "s"
    wavelength_unit: str = "nm"
    absolute_wavelengths: bool = True
    reference_samples: int = 200
    force_unit_scale: float = 1.0  # multiply imported force columns to get mN
    filename_pattern: str = r"(?P<user>[^_]+)_(?P<trial>\d+)"
    defaults: dict[str, Any] = field(default_factory=lambda: {"condition": "C0"})

    @classmethod
    def from_config(cls, cfg) -> "TextImportConfig":
        from omegaconf import DictConfig, OmegaConf

        data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
        return cls(**data)


def read_text_recording(path: str | Path, cfg: TextImportConfig, rec_id: str, calibration: FBGCalibration) -> dict[str, np.ndarray]:
    """One file -> store channels (time s, force mN, and fbg pm when wavelengths are given)."""
    path = Path(path)
    table = DelimitedTable(path, rec_id, cfg.delimiter, cfg.header)
    numeric = table.numeric
    t = table.time_seconds(cfg.columns["time"], cfg.time_format)
    out: dict[str, np.ndarray] = {"time": t}
    if "fbg" in cfg.columns and cfg.columns["fbg"]:
        refs = list(cfg.columns["fbg"])
        if len(refs) not in (6, 9):
            raise DataValidationError(str(path), f"'fbg' needs 6 or 9 columns, got {len(refs)}", rec_id, "fbg")
        lam = np.stack([numeric(r, "fbg") for r in refs[:6]], axis=1) * _WAVELENGTH_SCALE_TO_PM[cfg.wavelength_unit]
        if cfg.absolute_wavelengths:
            lam = lam - lam[: max(1, cfg.reference_samples)].mean(axis=0, keepdims=True)
        shifts = lam.reshape(-1, 2, 3)
        out["fbg"] = shifts.astype(np.float32)
        out["force"] = force_from_shifts(shifts, calibration).astype(np.float32)
    elif "force" in cfg.columns and cfg.columns["force"]:
        refs = list(cfg.columns["force"])
        if len(refs) != 2:
            raise DataValidationError(str(path), f"'force' needs 2 columns (Fx, Fy), got {len(refs)}", rec_id, "force")
        out["force"] = (np.stack([numeric(r, "force") for r in refs], axis=1) * cfg.force_unit_scale).astype(np.float32)
    else:
        raise DataValidationError(str(path), "config maps neither 'fbg' nor 'force' columns", rec_id, "columns")
    return out


def import_text_recordings(pattern: str | list[str], out_path: str | Path, cfg: TextImportConfig, calibration: FBGCalibration | None = None) -> Path:
    """Import every file matching ``pattern`` (a glob or a list of paths) into one store."""
    calibration = calibration or FBGCalibration()
    files = sorted(glob.glob(pattern)) if isinstance(pattern, str) else [str(p) for p in pattern]
    if not files:
        raise DataValidationError(str(pattern), "no files match")
    regex = re.compile(cfg.filename_pattern)
    with StoreWriter(out_path, SCLERAL_SCHEMA) as writer:
        for f in files:
            m = regex.search(Path(f).stem)
            if m is None:
                raise DataValidationError(f, f"file name does not match filename_pattern {cfg.filename_pattern!r}", field="filename")
            meta: dict[str, Any] = dict(cfg.defaults)
            meta.update(m.groupdict())
            meta["trial"] = int(meta.get("trial", 0))
            rec_id = f"{meta['user']}-T{meta['trial']:03d}"
            arrays = read_text_recording(f, cfg, rec_id, calibration)
            rate = float(1.0 / np.median(np.diff(arrays["time"]))) if len(arrays["time"]) > 1 else 0.0
            meta.update({"sample_rate_hz": round(rate, 3), "source": f, "duration_s": float(arrays["time"][-1])})
            writer.add(rec_id, arrays, meta, rates={k: rate for k in arrays})
    return Path(out_path)


def import_from_config(cfg: DictConfig) -> Path:
    """The import of ``python -m datasets.import_recordings`` (``cfg.importer``: files, out, text)."""
    return import_text_recordings(str(cfg.importer.files), cfg.importer.out, TextImportConfig.from_config(cfg.importer.text),
                                  FBGCalibration.from_config(cfg.dataset.calibration))
