"""Importer of real scleral recordings: delimited text as FBG interrogators log it.

Each file is one trial: a time column plus either nine raw FBG wavelengths (three fibres x three
segments; segments I and II enter Eq. 5-7) or two force columns. Column mapping (names, or 0-based
indices when there is no header), time format and wavelength units come from the config
(``conf/importer/scleral_text.yaml``); the text layout (delimiter incl. 'whitespace', comment lines,
a trailing character such as a backslash, header; blank lines and CR / CRLF line ends are always
handled) is the shared ``datasets.store.tabular.TextFormat``. Files are chosen by a list of globs
with excludes (``datasets.store.files.select_files``); every named group of the file-name pattern
becomes a manifest column (user, trial, condition, speed, ...); a recording id made from two files
is refused naming both.

The sample rate of each file is 1 / the median time step; it is written as the channels' ``rate_hz``
attribute and the manifest's ``sample_rate_hz``, and training reads it from there
(``datasets.scleral.rates``). Files of different rates are refused (one store per rate), and so is a
file whose clock has gaps or bursts (``rates.check_clock``).

Nothing is written unless every file passes: the store is built through ``StoreWriter``, which
renames into place only at the end.
"""

from __future__ import annotations

import glob
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from datasets.scleral.fbg import FBGCalibration, force_from_shifts
from datasets.scleral.labels import peak_force_mN
from datasets.scleral.rates import check_clock, same_rate
from datasets.scleral.schema import SCLERAL_SCHEMA
from datasets.store.errors import DataValidationError
from datasets.store.files import as_patterns, compose_id, filename_fields, select_files, unique_ids
from datasets.store.tabular import DelimitedTable, TextFormat
from datasets.store.writer import StoreWriter

_WAVELENGTH_SCALE_TO_PM = {"pm": 1.0, "nm": 1e3}


@dataclass
class TextImportConfig:
    """How to read one interrogator text file. ``columns`` maps a role to a column name or index.

    Roles: ``time``; ``fbg`` (list of 6 or 9: segment I fibres 1-3, segment II fibres 1-3, [III]);
    or ``force`` ([Fx, Fy]). ``time_format``: 's' | 'ms' | 'us' (numbers) or a strftime pattern.
    ``reference_samples``: the first N samples (tool unloaded) give each FBG's reference wavelength
    when the file holds absolute wavelengths (``absolute_wavelengths``). ``delimiter`` (one
    character or 'whitespace'), ``header``, ``comment`` and ``strip_trailing``: the ``TextFormat``.
    ``id_format``: the recording id from the metadata fields, e.g. ``"{user}-{speed}-T{trial:03d}"``
    (default: see ``recording_id``).
    """

    columns: dict[str, Any]
    delimiter: str = ","
    header: bool = True
    comment: str | None = "#"    # lines starting with it are skipped; None keeps every line
    strip_trailing: str = ""     # characters stripped from the end of every line (e.g. a trailing backslash)
    time_format: str = "s"
    wavelength_unit: str = "nm"
    absolute_wavelengths: bool = True
    reference_samples: int = 200
    force_unit_scale: float = 1.0  # multiply imported force columns to get mN
    filename_pattern: str = r"(?P<user>[^_]+)_(?P<trial>\d+)"
    id_format: str | None = None
    defaults: dict[str, Any] = field(default_factory=lambda: {"condition": "C0"})

    @classmethod
    def from_config(cls, cfg) -> "TextImportConfig":
        from omegaconf import DictConfig, OmegaConf

        data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown:
            raise KeyError(f"unknown scleral importer setting(s) importer.text.{unknown}; valid: {', '.join(cls.__dataclass_fields__)}")
        return cls(**data)

    @property
    def text(self) -> TextFormat:
        """The layout of the files for the shared text reader."""
        return TextFormat(self.delimiter, self.header, self.comment, self.strip_trailing or "")


def read_text_recording(path: str | Path, cfg: TextImportConfig, rec_id: str, calibration: FBGCalibration) -> dict[str, np.ndarray]:
    """One file -> store channels (time s, force mN, and fbg pm when wavelengths are given)."""
    path = Path(path)
    table = DelimitedTable(path, rec_id, fmt=cfg.text)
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


def recording_id(fields: dict[str, Any], cfg: TextImportConfig, pattern_groups: Sequence[str]) -> str:
    """``cfg.id_format`` filled from the metadata, or by default ``<user>-T<trial:03d>`` followed by
    ``-<value>`` of every other named group of the file-name pattern (so e.g. a speed or condition
    field keeps ``S01_3_fast`` and ``S01_3_slow`` apart)."""
    return compose_id(fields, cfg.id_format, "{user}-T{trial:03d}", ("user", "trial"), pattern_groups)


def file_meta(path: Path, cfg: TextImportConfig, groups: Sequence[str]) -> tuple[str, dict[str, Any]]:
    """(recording id, manifest fields) of one file: ``defaults`` updated by the file-name fields."""
    meta: dict[str, Any] = dict(cfg.defaults)
    meta.update(filename_fields(path, cfg.filename_pattern))
    try:
        meta["trial"] = int(meta.get("trial", 0))
    except (TypeError, ValueError):
        raise DataValidationError(str(path), f"trial {meta['trial']!r} from the file name is not an integer "
                                  f"(filename_pattern {cfg.filename_pattern!r})", field="trial") from None
    try:
        rid = recording_id(meta, cfg, groups)
    except (KeyError, ValueError, IndexError) as exc:
        raise DataValidationError(str(path), f"cannot make the recording id from {'id_format ' + repr(cfg.id_format) if cfg.id_format else 'user and trial'} "
                                  f"and the fields {sorted(meta)} (filename_pattern {cfg.filename_pattern!r}, defaults): {exc!r}",
                                  field="id_format" if cfg.id_format else "filename") from None
    if "/" in rid or not rid.strip():
        raise DataValidationError(str(path), f"recording id {rid!r} is empty or holds '/' (an HDF5 group separator): change id_format", field="id_format")
    return rid, meta


def sample_rate(time_s: np.ndarray) -> float:
    """1 / the median step (Hz) of a (T,) time axis in s, rounded to 1 mHz; 0 for a single sample."""
    return round(float(1.0 / np.median(np.diff(time_s))), 3) if len(time_s) > 1 else 0.0


def import_text_recordings(files: str | Path | Sequence[str | Path], out_path: str | Path, cfg: TextImportConfig,
                           calibration: FBGCalibration | None = None, exclude: str | Sequence[str] | None = None) -> Path:
    """Import every file matching ``files`` (a glob, or a list of globs / paths) and none of
    ``exclude`` into one store. Ids are checked for clashes before any file is read; files of
    different sample rates are refused (naming one file of each rate)."""
    calibration = calibration or FBGCalibration()
    patterns = as_patterns(files)
    for p in patterns:
        if not glob.has_magic(p) and not Path(p).is_file():
            raise DataValidationError(p, "no such file (importer.files: a glob or a list of globs / paths)")
    try:
        selected = select_files(patterns, exclude)
    except FileNotFoundError as exc:
        raise DataValidationError(str(patterns), str(exc)) from None
    groups = list(re.compile(cfg.filename_pattern).groupindex)
    planned = [(f, *file_meta(f, cfg, groups)) for f in selected]
    unique_ids((rid, f) for f, rid, _ in planned)  # a clash names both source files before anything is read
    first: tuple[float, Path] | None = None
    with StoreWriter(out_path, SCLERAL_SCHEMA) as writer:
        for f, rid, meta in planned:
            arrays = read_text_recording(f, cfg, rid, calibration)
            rate = sample_rate(arrays["time"])
            check_clock(arrays["time"], rate, str(f), rid)
            if first is None:
                first = (rate, f)
            elif not same_rate(rate, first[0]):
                raise DataValidationError(str(f), f"sampled at {rate:g} Hz, '{first[1]}' at {first[0]:g} Hz: one store holds one sample rate "
                                          "(import each rate into its own store with importer.files / importer.exclude)", rid, "time")
            meta.update({"sample_rate_hz": rate, "source": str(f), "duration_s": float(arrays["time"][-1]),
                         "peak_force_mN": peak_force_mN(arrays["force"])})
            writer.add(rid, arrays, meta, rates={k: rate for k in arrays})
    return Path(out_path)


def import_from_config(cfg: DictConfig) -> Path:
    """The import of ``python -m datasets.import_recordings`` (``cfg.importer``: files, exclude, out, text)."""
    files = cfg.importer.files
    files = files if isinstance(files, str) else list(files)
    exclude = cfg.importer.get("exclude")
    exclude = exclude if exclude is None or isinstance(exclude, str) else list(exclude)
    return import_text_recordings(files, cfg.importer.out, TextImportConfig.from_config(cfg.importer.text),
                                  FBGCalibration.from_config(cfg.dataset.calibration), exclude)
