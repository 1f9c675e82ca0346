"""Importer of real scleral recordings: delimited text as FBG interrogators log it.

Each file is one trial: a time column plus either nine raw FBG wavelengths (three fibres x three
segments; segments I and II enter Eq. 5-7) or two force columns. Column mapping (names, or 0-based
indices when there is no header, or ``column_names`` for a headerless file), time format and
wavelength units come from the config (``conf/importer/scleral_text.yaml``); the text layout is the
shared ``datasets.store.tabular.TextFormat``: delimiter (one character, 'whitespace', or a regular
expression), or a ``line_pattern`` whose named groups are the columns; comment lines, a trailing
character such as a backslash, header; blank lines and CR / CRLF line ends are always handled; a last
line cut off mid-line is refused unless ``allow_truncated_last_line``. A raw interrogator line such as
``12-03-04.123456: 1535.1, 1545.2 , ...`` imports as it is (``delimiter: "\\s*[:,]\\s*"``,
``time_format: "%H-%M-%S.%f"``); a time of day that passes midnight is read as the next day, logged
and counted in the manifest (``midnight_wraps``).

Wavelengths: ``columns.fbg`` lists 6 or 9 columns in the declared ``channel_order``
(``segment_major``: segment I fibres 1-3, segment II fibres 1-3[, segment III]; ``fibre_major``:
fibre 1 segments I-II[-III], fibre 2, fibre 3, the order in which an interrogator lists the peaks of
its channels). With absolute wavelengths the order is checked against the bands: the gratings of one
fibre sit at distinct Bragg wavelengths, so a fibre whose gratings read within 0.5 nm of one another
is refused (the order is probably the other one), and so is a grating outside its segment's declared
``segment_bands_nm`` or outside 500-2000 nm (a wrong ``wavelength_unit``). Segment III and file
columns mapped to no role are not stored: the manifest's ``dropped_columns`` names them (and the log
once per set). The reference window (``reference_samples``, the tool unloaded) must fit in the
recording; a longer one is refused with both lengths.

Force from wavelengths needs a declared ``calibration``: ``paper`` (the paper's K_I, K_II and
delta_l = 4 mm, right only for the paper's tool), a YAML / JSON file with ``k_one``, ``k_two`` (3 x 2,
pm / (mN mm)) and ``delta_l_mm``, or such a mapping inline. Without one an import of wavelengths is
refused; nothing is assumed. The manifest's ``calibration`` records the source (a file with its
SHA-256). A force-column import needs none (``calibration``: 'not used (force columns)').

Files are chosen by a list of globs with excludes (``datasets.store.files.select_files``); every
named group of the file-name pattern becomes a manifest column (user, trial, condition, speed, ...);
``defaults`` fill the fields a file name does not give (a null default is none), in the manifest
only: the default recording id is made from the file name's own fields (see ``recording_id``); an
``id_format`` may use any field, defaults included. A recording id made from two files is refused
naming both.

The sample rate of each file is 1 / the median time step; it is written as the channels' ``rate_hz``
attribute and the manifest's ``sample_rate_hz``, and training reads it from there
(``datasets.scleral.rates``). Files of different rates are refused (one store per rate), and so is a
file whose clock has gaps or bursts (``rates.check_clock``).

Nothing is written unless every file passes: the store is built through ``StoreWriter``, which
renames into place only at the end.
"""

from __future__ import annotations

import glob
import hashlib
import logging
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig

from core.errors import ConfigError, DataValidationError, UnknownNameError
from datasets.scleral.fbg import FBGCalibration, force_from_shifts
from datasets.scleral.labels import peak_force_mN
from datasets.scleral.rates import check_clock, same_rate
from datasets.scleral.schema import SCLERAL_SCHEMA
from datasets.store.files import as_patterns, filename_fields, select_files, unique_ids
from datasets.store.tabular import DelimitedTable, TextFormat
from datasets.store.writer import StoreWriter

log = logging.getLogger(__name__)

_WAVELENGTH_SCALE_TO_PM = {"pm": 1.0, "nm": 1e3}
CHANNEL_ORDERS = ("segment_major", "fibre_major")
SEGMENTS = ("I", "II", "III")
FBG_RANGE_NM = (500.0, 2000.0)   # any FBG interrogator's band; a median outside it is a wrong wavelength_unit
MIN_GRATING_SEPARATION_NM = 0.5  # gratings of one fibre closer than this cannot be told apart by an interrogator
CALIBRATION_KEYS = ("k_one", "k_two", "delta_l_mm")
NO_CALIBRATION = (
    "force from wavelengths needs a declared calibration, and none is set: importer.text.calibration=paper for the paper's "
    "K_I, K_II and delta_l = 4 mm (right only for the paper's tool), or importer.text.calibration=<file.yaml> with your tool's "
    "k_one, k_two (3 x 2, pm / (mN mm)) and delta_l_mm; no coefficients are assumed")


@dataclass
class TextImportConfig:
    """How to read one interrogator text file. ``columns`` maps a role to a column name or index.

    Roles: ``time``; ``fbg`` (6 or 9 columns in ``channel_order``: 'segment_major' = segment I
    fibres 1-3, segment II fibres 1-3[, segment III]; 'fibre_major' = fibre 1 segments I-II[-III],
    fibre 2, fibre 3); or ``force`` ([Fx, Fy]). ``time_format``: 's' | 'ms' | 'us' (numbers) or a
    strftime pattern. ``reference_samples``: the first N samples (tool unloaded) give each FBG's
    reference wavelength when the file holds absolute wavelengths (``absolute_wavelengths``); N must
    not exceed the recording. ``segment_bands_nm``: optional [low, high] nm of each segment's gratings,
    checked. ``calibration``: 'paper', a YAML / JSON file or a mapping (k_one, k_two, delta_l_mm);
    required for ``fbg``. ``delimiter`` (one character, 'whitespace' or a regular expression),
    ``header``, ``comment``, ``strip_trailing``, ``line_pattern``, ``column_names`` and
    ``allow_truncated_last_line``: the ``TextFormat``. ``id_format``: the recording id from the
    metadata, e.g. ``"{user}-{speed}-T{trial:03d}"`` (default: see ``recording_id``).
    """

    columns: dict[str, Any]
    delimiter: str = ","
    header: bool = True
    comment: str | None = "#"    # lines starting with it are skipped; None keeps every line
    strip_trailing: str = ""     # characters stripped from the end of every line (e.g. a trailing backslash)
    line_pattern: str | None = None            # a regex whose named groups are the columns (instead of a delimiter)
    column_names: list[str] | None = None      # names of a headerless file's columns
    allow_truncated_last_line: bool = False    # drop (with a warning) a last line cut off mid-line instead of refusing
    time_format: str = "s"
    wavelength_unit: str = "nm"
    absolute_wavelengths: bool = True
    reference_samples: int = 200
    channel_order: str = "segment_major"
    segment_bands_nm: list[list[float]] | None = None
    calibration: Any = None
    force_unit_scale: float = 1.0  # multiply imported force columns to get mN
    filename_pattern: str = r"(?P<user>[^_]+)_(?P<trial>\d+)"
    id_format: str | None = None
    defaults: dict[str, Any] = field(default_factory=lambda: {"condition": "C0"})

    def __post_init__(self) -> None:
        if not isinstance(self.columns, Mapping) or self.columns.get("time") is None:
            raise ConfigError(f"importer.text.columns must map 'time' (and 'fbg' or 'force'); got {self.columns!r}")
        if self.wavelength_unit not in _WAVELENGTH_SCALE_TO_PM:
            raise ConfigError(f"importer.text.wavelength_unit {self.wavelength_unit!r}: one of {', '.join(_WAVELENGTH_SCALE_TO_PM)}")
        if self.channel_order not in CHANNEL_ORDERS:
            raise ConfigError(f"importer.text.channel_order {self.channel_order!r}: one of {', '.join(CHANNEL_ORDERS)}")
        if not isinstance(self.reference_samples, int) or isinstance(self.reference_samples, bool) or self.reference_samples < 1:
            raise ConfigError(f"importer.text.reference_samples {self.reference_samples!r}: a whole number of samples, at least 1")
        if self.segment_bands_nm is not None:
            bands = [list(b) for b in self.segment_bands_nm]
            if not 2 <= len(bands) <= 3 or any(len(b) != 2 or not float(b[0]) < float(b[1]) for b in bands):
                raise ConfigError(f"importer.text.segment_bands_nm {bands}: [low, high] nm of segment I, II[, III], low < high")
            self.segment_bands_nm = [[float(lo), float(hi)] for lo, hi in bands]
        self.defaults = dict(self.defaults or {})
        _ = self.text  # validates the layout (a bad delimiter or line_pattern fails here, before any file is read)

    @classmethod
    def from_config(cls, cfg) -> "TextImportConfig":
        from omegaconf import DictConfig, OmegaConf

        data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown:
            raise UnknownNameError(f"unknown scleral importer setting(s) importer.text.{unknown}; valid: {', '.join(cls.__dataclass_fields__)}")
        return cls(**data)

    @property
    def text(self) -> TextFormat:
        """The layout of the files for the shared text reader."""
        return TextFormat(self.delimiter, self.header, self.comment, self.strip_trailing or "", self.line_pattern,
                          tuple(self.column_names) if self.column_names is not None else None, bool(self.allow_truncated_last_line))

    @property
    def wavelengths(self) -> bool:
        return bool(self.columns.get("fbg"))


def declared_calibration(spec: Any) -> tuple[FBGCalibration, str]:
    """(calibration, its source for the manifest) of ``importer.text.calibration``: 'paper', a
    YAML / JSON file or a mapping with k_one, k_two (3 x 2) and delta_l_mm. None is refused
    (``NO_CALIBRATION``); a file that is missing or malformed is refused naming it and the key."""
    if spec is None:
        raise ConfigError(NO_CALIBRATION)
    if isinstance(spec, str) and spec.strip().lower() == "paper":
        return FBGCalibration(), "paper (K_I, K_II of Section III-A-2, delta_l 4 mm)"
    if isinstance(spec, Mapping):
        return _calibration_from(dict(spec), "importer.text.calibration"), "inline (importer.text.calibration)"
    import yaml

    path = Path(str(spec))
    if not path.is_file():
        raise DataValidationError(str(path), "calibration file does not exist (importer.text.calibration: paper, or a YAML / JSON "
                                  "file with k_one, k_two, delta_l_mm)", field="calibration")
    raw = path.read_bytes()
    try:
        data = yaml.safe_load(raw.decode("utf-8-sig"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise DataValidationError(str(path), f"calibration file is not YAML / JSON: {' '.join(str(exc).split())}", field="calibration") from None
    if not isinstance(data, dict):
        raise DataValidationError(str(path), f"calibration file must map {', '.join(CALIBRATION_KEYS)}; it holds a {type(data).__name__}",
                                  field="calibration")
    return _calibration_from(data, str(path)), f"file {path} (sha256 {hashlib.sha256(raw).hexdigest()[:12]})"


def _calibration_from(data: dict[str, Any], where: str) -> FBGCalibration:
    unknown, missing = sorted(set(data) - set(CALIBRATION_KEYS)), [k for k in CALIBRATION_KEYS if k not in data]
    if unknown or missing:
        raise DataValidationError(where, f"calibration keys: missing {missing}, unknown {unknown}; give exactly {', '.join(CALIBRATION_KEYS)}",
                                  field="calibration")
    mats = {}
    for key in ("k_one", "k_two"):
        try:
            m = np.asarray(data[key], dtype=float)
        except (TypeError, ValueError):
            m = np.full(0, np.nan)
        if m.shape != (3, 2) or not np.isfinite(m).all() or np.linalg.matrix_rank(m) < 2:
            raise DataValidationError(where, f"{key} must be a 3 x 2 matrix of finite numbers of rank 2 (rows fibres 1-3, columns Mx, My); "
                                      f"got {data[key]!r}", field=key)
        mats[key] = m
    try:
        delta = float(data["delta_l_mm"])
    except (TypeError, ValueError):
        delta = float("nan")
    if not np.isfinite(delta) or delta <= 0:
        raise DataValidationError(where, f"delta_l_mm must be a positive number of mm; got {data['delta_l_mm']!r}", field="delta_l_mm")
    return FBGCalibration(mats["k_one"], mats["k_two"], delta)


def segment_major(refs: Sequence[Any], order: str) -> list[Any]:
    """The 6 or 9 wavelength columns of ``refs`` (in ``order``) as segment I fibres 1-3, segment II
    fibres 1-3[, segment III fibres 1-3]."""
    n_seg = len(refs) // 3
    if order == "segment_major":
        return list(refs)
    return [refs[f * n_seg + s] for s in range(n_seg) for f in range(3)]


def check_bands(lam_nm: np.ndarray, names: list[str], cfg: TextImportConfig, path: Path, rec_id: str) -> None:
    """Absolute wavelengths (T, 6 or 9) nm in segment-major order against what a tool can read: every
    grating inside 500-2000 nm (else the unit is wrong), inside its segment's ``segment_bands_nm``
    when declared, and the gratings of one fibre at least 0.5 nm apart (they share the fibre, so
    their Bragg wavelengths differ; gratings that coincide mean the ``channel_order`` is the other one)."""
    med = np.median(lam_nm, axis=0)
    n_seg = len(names) // 3
    where = [f"segment {SEGMENTS[j // 3]} fibre {j % 3 + 1}" for j in range(len(names))]
    for j, m in enumerate(med):
        if not FBG_RANGE_NM[0] <= m <= FBG_RANGE_NM[1]:
            raise DataValidationError(str(path), f"column {names[j]!r} ({where[j]}) reads {m:g} nm, not an FBG wavelength "
                                      f"({FBG_RANGE_NM[0]:g}-{FBG_RANGE_NM[1]:g} nm): check importer.text.wavelength_unit "
                                      f"({cfg.wavelength_unit}) and the column mapping", rec_id, names[j])
    if cfg.segment_bands_nm:
        for j, m in enumerate(med):
            s = j // 3
            if s < len(cfg.segment_bands_nm):
                lo, hi = cfg.segment_bands_nm[s]
                if not lo <= m <= hi:
                    raise DataValidationError(str(path), f"column {names[j]!r} read as {where[j]} (channel_order {cfg.channel_order}) lies at "
                                              f"{m:.3f} nm, outside segment {SEGMENTS[s]}'s band [{lo:g}, {hi:g}] nm (segment_bands_nm): "
                                              "check the order of columns.fbg and importer.text.channel_order", rec_id, names[j])
    other = CHANNEL_ORDERS[1 - CHANNEL_ORDERS.index(cfg.channel_order)]
    for f in range(3):
        idx = [s * 3 + f for s in range(n_seg)]
        vals = med[idx]
        gaps = np.abs(vals[:, None] - vals[None, :])[np.triu_indices(len(idx), 1)]
        if (gaps < MIN_GRATING_SEPARATION_NM).any():
            cols = ", ".join(f"{names[j]!r} {med[j]:.3f} nm" for j in idx)
            raise DataValidationError(str(path), f"the gratings of fibre {f + 1} as channel_order {cfg.channel_order} reads them ({cols}) "
                                      f"lie within {MIN_GRATING_SEPARATION_NM} nm of one another, but the gratings of one fibre have "
                                      f"distinct Bragg wavelengths: the columns are probably {other} (importer.text.channel_order={other})",
                                      rec_id, "fbg")


def read_text_recording(path: str | Path, cfg: TextImportConfig, rec_id: str,
                        calibration: FBGCalibration | None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """One file -> (store channels: time s, force mN, and fbg pm when wavelengths are given;
    manifest fields of the reading: dropped_columns, midnight_wraps, dropped_last_line)."""
    path = Path(path)
    table = DelimitedTable(path, rec_id, fmt=cfg.text)
    numeric = table.numeric
    t = table.time_seconds(cfg.columns["time"], cfg.time_format)
    out: dict[str, np.ndarray] = {"time": t}
    used = {table.column(cfg.columns["time"], "time")[0]}
    not_stored: list[str] = []
    if cfg.wavelengths:
        refs = list(cfg.columns["fbg"])
        if len(refs) not in (6, 9):
            raise DataValidationError(str(path), f"'fbg' needs 6 or 9 columns, got {len(refs)}", rec_id, "fbg")
        refs = segment_major(refs, cfg.channel_order)
        names = [table.column(r, "fbg")[0] for r in refs]
        used.update(names)
        lam = np.stack([numeric(r, "fbg") for r in refs], axis=1) * _WAVELENGTH_SCALE_TO_PM[cfg.wavelength_unit]
        if cfg.absolute_wavelengths:
            check_bands(lam / 1e3, names, cfg, path, rec_id)
            if cfg.reference_samples > len(t):
                raise DataValidationError(str(path), f"the reference window (reference_samples) of {cfg.reference_samples} samples is longer "
                                          f"than the recording, {len(t)} samples ({t[-1]:.3f} s): the unloaded reference must be a part of "
                                          "it; lower importer.text.reference_samples", rec_id, "reference_samples")
            lam = lam - lam[: cfg.reference_samples].mean(axis=0, keepdims=True)
        shifts = lam[:, :6].reshape(-1, 2, 3)
        not_stored = [f"{n} (segment III)" for n in names[6:]]
        out["fbg"] = shifts.astype(np.float32)
        out["force"] = force_from_shifts(shifts, calibration).astype(np.float32)
    elif "force" in cfg.columns and cfg.columns["force"]:
        refs = list(cfg.columns["force"])
        if len(refs) != 2:
            raise DataValidationError(str(path), f"'force' needs 2 columns (Fx, Fy), got {len(refs)}", rec_id, "force")
        used.update(table.column(r, "force")[0] for r in refs)
        out["force"] = (np.stack([numeric(r, "force") for r in refs], axis=1) * cfg.force_unit_scale).astype(np.float32)
    else:
        raise DataValidationError(str(path), "config maps neither 'fbg' nor 'force' columns", rec_id, "columns")
    not_stored += [str(c) for c in table.columns if str(c) not in used]
    info = {"dropped_columns": " ".join(not_stored), "midnight_wraps": len(table.midnight_wraps), "dropped_last_line": table.dropped_line}
    return out, info


def recording_id(file_fields: dict[str, Any], meta: dict[str, Any], cfg: TextImportConfig, pattern_groups: Sequence[str]) -> str:
    """``cfg.id_format`` filled from the metadata (file-name fields over ``defaults``), or by default
    from the file name's own fields only, joined by '-': its user, ``T<trial:03d>``, then the value
    of every other named group of the file-name pattern (so e.g. a speed or condition field keeps
    ``S01_3_fast`` and ``S01_3_slow`` apart). A default never enters the default id (a folder of one
    user's files with ``defaults.user`` gives ids ``T001``, ``T002``, ...: set ``id_format`` to put it in)."""
    if cfg.id_format:
        return cfg.id_format.format(**meta)
    parts = [str(file_fields["user"])] if file_fields.get("user") not in (None, "") else []
    if file_fields.get("trial") not in (None, ""):
        parts.append(f"T{int(file_fields['trial']):03d}")
    parts += [str(file_fields[g]) for g in pattern_groups if g not in ("user", "trial") and file_fields.get(g) not in (None, "")]
    if not parts:
        raise UnknownNameError("the file name gives no field (filename_pattern's groups) for the recording id")
    return "-".join(parts)


def file_meta(path: Path, cfg: TextImportConfig, groups: Sequence[str]) -> tuple[str, dict[str, Any]]:
    """(recording id, manifest fields) of one file: ``defaults`` (null ones left out) updated by
    the file-name fields."""
    found = filename_fields(path, cfg.filename_pattern)
    meta: dict[str, Any] = {k: v for k, v in cfg.defaults.items() if v is not None}
    meta.update(found)
    try:
        meta["trial"] = int(meta.get("trial", 0))
        if "trial" in found:
            found["trial"] = meta["trial"]
    except (TypeError, ValueError):
        origin = "the file name" if "trial" in found else "importer.text.defaults"
        raise DataValidationError(str(path), f"trial {meta['trial']!r} from {origin} is not an integer "
                                  f"(filename_pattern {cfg.filename_pattern!r})", field="trial") from None
    try:
        rid = recording_id(found, meta, cfg, groups)
    except (KeyError, ValueError, IndexError) as exc:
        raise DataValidationError(str(path), f"cannot make the recording id from {'id_format ' + repr(cfg.id_format) if cfg.id_format else 'the file name'} "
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
    ``exclude`` into one store. Wavelengths need a calibration: ``calibration`` given here, else the
    one ``cfg.calibration`` declares (none: refused). Ids are checked for clashes before any file is
    read; files of different sample rates are refused (naming one file of each rate)."""
    if not cfg.wavelengths:
        source = "not used (force columns)"
    elif calibration is not None:
        source = "FBGCalibration given to import_text_recordings"
    else:
        calibration, source = declared_calibration(cfg.calibration)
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
    reported: set[str] = set()
    with StoreWriter(out_path, SCLERAL_SCHEMA) as writer:
        for f, rid, meta in planned:
            arrays, info = read_text_recording(f, cfg, rid, calibration)
            if info["dropped_columns"] and info["dropped_columns"] not in reported:
                reported.add(info["dropped_columns"])
                log.warning("file '%s': columns not imported: %s (the manifest's dropped_columns names them per recording)",
                            f, info["dropped_columns"])
            rate = sample_rate(arrays["time"])
            check_clock(arrays["time"], rate, str(f), rid)
            if first is None:
                first = (rate, f)
            elif not same_rate(rate, first[0]):
                raise DataValidationError(str(f), f"sampled at {rate:g} Hz, '{first[1]}' at {first[0]:g} Hz: one store holds one sample rate "
                                          "(import each rate into its own store with importer.files / importer.exclude)", rid, "time")
            meta.update({"sample_rate_hz": rate, "source": str(f), "duration_s": float(arrays["time"][-1]),
                         "peak_force_mN": peak_force_mN(arrays["force"]), "calibration": source,
                         "channel_order": cfg.channel_order if cfg.wavelengths else "", **info})
            writer.add(rid, arrays, meta, rates={k: rate for k in arrays})
    return Path(out_path)


def import_from_config(cfg: DictConfig) -> Path:
    """The import of ``python -m datasets.import_recordings`` (``cfg.importer``: files, exclude, out,
    text). The calibration is ``importer.text.calibration``'s, never the simulator's
    ``dataset.calibration``."""
    files = cfg.importer.files
    files = files if isinstance(files, str) else list(files)
    exclude = cfg.importer.get("exclude")
    exclude = exclude if exclude is None or isinstance(exclude, str) else list(exclude)
    return import_text_recordings(files, cfg.importer.out, TextImportConfig.from_config(cfg.importer.text), None, exclude)
