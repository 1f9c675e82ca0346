"""Importer of real perforation demonstrations: delimited text or HDF5, one file per demonstration.

Each file holds time, tip force and the pushing depth (or another displacement such as a jaw angle),
optionally the robot's velocity and a perforation marker. Columns (text: names, or 0-based indices
without a header; HDF5: dataset paths), units and scale factors come from the config
(``conf/importer/perforation.yaml``); the text layout (delimiter incl. 'whitespace', comment lines,
a trailing character, header) is the shared ``datasets.store.tabular.TextFormat``. Files are chosen
by a list of globs with excludes (``datasets.store.files.select_files``); every named group of the
file-name pattern becomes a manifest column (operator, demonstration, tissue, speed, ...) and a
recording id made from two files is refused naming both.

A recording need not contain a perforation. The manifest says for each recording whether it has one
(``perforated``), how that was decided (``perforation_source``) and why (``perforation_reason``):

- ``column``: the mapped marker column's first non-zero sample is the first one after the tear;
- ``none_marker``: the marker column is mapped and stays zero (an event-free recording);
- ``none_declared``: a metadata field (``declared_field``, from the file name or ``defaults``) has
  one of ``event_free_values`` (e.g. ``O1_3_intact.csv``), or detection is off (``choose: none``);
- ``detected``: found from the force drop (``detect_events``): a drop of ``drop_fraction`` of the
  peak within ``window_ms`` that counts only while the displacement advances or holds (a drop while
  the tool retracts / the jaws open is a release, not a tear), from a peak of at least
  ``min_peak_N`` and ``min_peak_fraction`` of the trace's largest force; among several candidates
  the first or the largest (``choose``), with a warning logged and kept in ``detection_warning``;
- ``none_detected``: no candidate qualifies (``perforation_reason`` counts the rejected releases);
  with ``require_event: true`` this is an error instead.

An event-free recording has ``f_p`` null and ``perforation_index`` = its sample count (every sample
is "before perforation"). Nothing is written unless every file passes.
"""

from __future__ import annotations

import glob
import logging
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from omegaconf import DictConfig
from scipy.ndimage import median_filter

from datasets.perforation.schema import PERFORATION_SCHEMA
from datasets.store.errors import DataValidationError
from datasets.store.files import as_patterns, compose_id, filename_fields, select_files, unique_ids
from datasets.store.tabular import TIME_SCALE, DelimitedTable, TextFormat
from datasets.store.writer import StoreWriter

log = logging.getLogger(__name__)

CHOICES = ("first", "largest", "none")
DEFAULT_EVENT_FREE_VALUES = ("no", "none", "false", "0", "intact", "nocut", "no_cut", "notissue", "no_tissue", "event_free")


@dataclass
class DropDetection:
    """Perforation = the peak before a force drop of at least ``drop_fraction`` of the peak within
    ``window_ms``, on the force median-filtered over ``median_samples``, while the displacement
    advances or holds (it may retract by at most ``retract_fraction`` of the trace's displacement
    range over the drop; ``advance_sign`` -1 for a displacement that decreases as the tool pushes in
    or the jaws close). The peak must reach ``min_peak_N`` (N) and ``min_peak_fraction`` of the
    trace's largest (filtered) force. ``choose``: first | largest (drop) among several candidates,
    or none (no detection: a recording without a marker or declaration has no event).
    ``require_event``: a recording where nothing qualifies is an error instead of event-free."""

    drop_fraction: float = 0.5
    window_ms: float = 20.0
    min_peak_N: float = 0.5
    min_peak_fraction: float = 0.5
    median_samples: int = 5
    retract_fraction: float = 0.02
    advance_sign: float = 1.0
    choose: str = "largest"
    require_event: bool = False

    def __post_init__(self) -> None:
        if self.choose not in CHOICES:
            raise ValueError(f"importer.settings.detection.choose must be one of {', '.join(CHOICES)}, got {self.choose!r}")
        if self.advance_sign not in (1, -1, 1.0, -1.0):
            raise ValueError(f"importer.settings.detection.advance_sign must be 1 or -1, got {self.advance_sign!r}")


@dataclass(frozen=True)
class DropEvent:
    """One candidate drop: ``index`` = first sample after the peak, ``f_p`` the filtered peak (N),
    ``drop_N`` the fall within the window, ``retraction`` the largest retraction of the displacement
    over the drop (displacement unit, >= 0), ``release`` whether it disqualifies the drop."""

    index: int
    f_p: float
    drop_N: float
    retraction: float
    release: bool


@dataclass
class PerforationImportConfig:
    """How to read one demonstration. ``columns`` maps roles (time, force, depth, [velocity],
    [perforation]) to column names / indices (text) or dataset paths (hdf5)."""

    columns: dict[str, Any]
    format: str = "text"          # text | hdf5
    delimiter: str = ","          # one character or 'whitespace'
    header: bool = True
    comment: str | None = "#"     # lines starting with it are skipped; null keeps every line
    strip_trailing: str = ""      # characters stripped from the end of every line (e.g. a trailing backslash)
    time_format: str = "s"        # s | ms | us, or a strftime pattern (text only)
    force_scale: float = 1.0      # multiply to get N
    depth_scale: float = 1.0      # multiply to get the displacement unit below
    depth_unit: str = "mm"
    velocity_scale: float = 1.0   # multiply to get depth_unit per second
    filename_pattern: str = r"(?P<operator>[^_]+)_(?P<demonstration>\d+)"
    id_format: str | None = None  # e.g. "{operator}-{tissue}-D{demonstration:03d}"; None: see ``recording_id``
    defaults: dict[str, Any] = field(default_factory=lambda: {"operator": "O1"})
    declared_field: str = "perforated"  # metadata field that declares a recording with / without an event
    event_free_values: tuple[str, ...] = DEFAULT_EVENT_FREE_VALUES
    detection: DropDetection = field(default_factory=DropDetection)

    @classmethod
    def from_config(cls, cfg) -> "PerforationImportConfig":
        from omegaconf import DictConfig, OmegaConf

        data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
        data["detection"] = DropDetection(**(data.get("detection") or {}))
        if data.get("event_free_values") is not None:
            data["event_free_values"] = tuple(str(v).lower() for v in data["event_free_values"])
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown:
            raise KeyError(f"unknown perforation importer setting(s) {unknown}; valid: {', '.join(cls.__dataclass_fields__)}")
        return cls(**data)

    @property
    def text(self) -> TextFormat:
        return TextFormat(self.delimiter, self.header, self.comment, self.strip_trailing or "")


def detect_events(force_N: np.ndarray, depth: np.ndarray | None, sample_rate_hz: float, det: DropDetection) -> list[DropEvent]:
    """Every drop of the trace that qualifies by size and peak (tears and releases), in time order.

    force_N, depth: (T,) in N and the displacement unit; depth None skips the release test. Samples
    whose next ``window_ms`` fall by ``drop_fraction`` of their force are grouped into one drop when
    less than a window apart; its peak is the highest force in the window before the steepest fall."""
    raw = np.asarray(force_N, dtype=float)
    n = len(raw)
    if n < 2:
        return []
    m = max(1, int(det.median_samples))
    f = median_filter(raw, size=m, mode="nearest")
    w = max(1, int(round(det.window_ms * sample_rate_hz / 1000)))
    pad = np.concatenate([f[1:], np.full(w, np.inf)])
    ahead = np.lib.stride_tricks.sliding_window_view(pad, w)[:n].min(axis=1)  # lowest force in the next w samples
    drop = f - ahead
    floor = max(float(det.min_peak_N), float(det.min_peak_fraction) * float(np.max(f)))
    ok = (f >= floor) & (drop >= det.drop_fraction * f) & np.isfinite(ahead)
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return []
    x = None
    if depth is not None:
        x = median_filter(np.asarray(depth, dtype=float), size=m, mode="nearest") * float(det.advance_sign)
        span = float(np.ptp(x)) if len(x) else 0.0
        tolerance = det.retract_fraction * span
    groups = np.split(idx, np.flatnonzero(np.diff(idx) > w) + 1)
    events = []
    for g in groups:
        i = int(g[np.argmax(drop[g])])
        lo = max(0, i - w)
        peak_med = lo + int(np.argmax(f[lo : i + 1]))
        a, b = max(0, peak_med - m), min(n, peak_med + m + 1)
        peak = a + int(np.argmax(raw[a:b]))  # the median filter rounds the edge off: the raw maximum next to it
        end = min(n, i + 1 + w)
        trough = i + 1 + int(np.argmin(f[i + 1 : end])) if i + 1 < end else i
        retraction = 0.0
        if x is not None:
            retraction = float(max(0.0, x[peak_med] - np.min(x[peak_med : trough + 1])))
        release = x is not None and retraction > tolerance
        events.append(DropEvent(peak + 1, float(f[peak_med]), float(drop[i]), retraction, bool(release)))
    return events


def detect_perforation(force_N: np.ndarray, sample_rate_hz: float, det: DropDetection, depth: np.ndarray | None = None) -> tuple[int, float] | None:
    """(perforation_index, f_p) of the chosen tear (``det.choose``), or None when no drop qualifies.
    perforation_index is the first sample after the peak; f_p the (median-filtered) peak force."""
    tears = [e for e in detect_events(force_N, depth, sample_rate_hz, det) if not e.release]
    if not tears or det.choose == "none":
        return None
    e = tears[0] if det.choose == "first" else max(tears, key=lambda e: e.drop_N)
    return e.index, e.f_p


TIME_UNIT_ATTRS = ("unit", "units")   # attributes an HDF5 time dataset may name its unit in


def hdf5_time_scale(path: Path, cfg: PerforationImportConfig, rec_id: str, attrs: dict[str, Any]) -> float:
    """Seconds per unit of an HDF5 time dataset: the configured ``time_format`` (s | ms | us; a
    strftime pattern is for text files), checked against a ``unit`` / ``units`` attribute of the
    dataset when it has one. Anything else is refused, naming the file and the setting."""
    field_ = str(cfg.columns.get("time"))
    if cfg.time_format not in TIME_SCALE:
        raise DataValidationError(str(path), f"time_format {cfg.time_format!r} is not a unit of numeric times ({', '.join(TIME_SCALE)}); "
                                             "HDF5 times are numbers: set importer.settings.time_format to their unit", rec_id, "time_format")
    for key in TIME_UNIT_ATTRS:
        if key in attrs:
            unit = str(attrs[key]).strip().lower()
            unit = {"sec": "s", "second": "s", "seconds": "s", "msec": "ms", "millisecond": "ms", "milliseconds": "ms",
                    "usec": "us", "µs": "us", "microsecond": "us", "microseconds": "us"}.get(unit, unit)
            if unit not in TIME_SCALE:
                raise DataValidationError(str(path), f"dataset {field_!r} says its unit is {attrs[key]!r} (attribute '{key}'), not one of "
                                                     f"{', '.join(TIME_SCALE)}: convert the times to s, ms or us", rec_id, field_)
            if unit != cfg.time_format:
                raise DataValidationError(str(path), f"dataset {field_!r} says its unit is {attrs[key]!r} (attribute '{key}') but "
                                                     f"importer.settings.time_format={cfg.time_format}: set time_format={unit}", rec_id, field_)
    return TIME_SCALE[cfg.time_format]


def _read_hdf5(path: Path, cfg: PerforationImportConfig, rec_id: str) -> dict[str, np.ndarray]:
    try:
        h5 = h5py.File(path, "r")
    except OSError as exc:
        raise DataValidationError(str(path), f"not a readable HDF5 file: {exc}", rec_id) from exc
    out: dict[str, np.ndarray] = {}
    time_attrs: dict[str, Any] = {}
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
            if role == "time":
                time_attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in h5[str(ref)].attrs.items()}
    if "time" in out:
        t = out["time"] * hdf5_time_scale(path, cfg, rec_id, time_attrs)
        steps = np.diff(t)
        if (steps <= 0).any():
            i = int(np.argmax(steps <= 0)) + 1
            raise DataValidationError(str(path), f"sample {i}: timestamps not strictly increasing", rec_id, str(cfg.columns["time"]))
        out["time"] = t - t[0]
    return out


def _read_text(path: Path, cfg: PerforationImportConfig, rec_id: str) -> dict[str, np.ndarray]:
    table = DelimitedTable(path, rec_id, fmt=cfg.text)
    out = {"time": table.time_seconds(cfg.columns["time"], cfg.time_format)}
    for role in ("force", "depth", "velocity", "perforation"):
        ref = cfg.columns.get(role)
        if ref is not None:
            out[role] = table.numeric(ref, role)
    return out


def declared_event_free(meta: dict[str, Any], cfg: PerforationImportConfig) -> bool | None:
    """What the metadata says: True (no event), False (an event), None (nothing declared)."""
    value = meta.get(cfg.declared_field)
    if value is None or str(value).strip() == "":
        return None
    return str(value).strip().lower() in cfg.event_free_values


def _event_free(n: int, source: str, reason: str) -> dict[str, Any]:
    return {"perforated": False, "f_p": None, "perforation_index": int(n), "perforation_source": source, "perforation_reason": reason}


def _locate_event(path: Path, cfg: PerforationImportConfig, rec_id: str, channels: dict[str, np.ndarray], marker: np.ndarray | None,
                  rate: float, declared: bool | None, declared_value: Any = None) -> dict[str, Any]:
    """The manifest fields about the perforation: perforated, f_p, perforation_index, _source, _reason,
    candidate_events, releases_rejected, detection_warning."""
    n, det = len(channels["force"]), cfg.detection
    info: dict[str, Any] = {"candidate_events": 0, "releases_rejected": 0, "detection_warning": ""}
    field_ref = cfg.declared_field
    if marker is not None:
        ref = str(cfg.columns["perforation"])
        marked = np.flatnonzero(marker != 0)
        if len(marked) == 0:
            if declared is False:
                raise DataValidationError(str(path), f"declared with an event ({field_ref}) but the perforation column has no non-zero sample",
                                          rec_id, ref)
            return {**info, **_event_free(n, "none_marker", f"perforation column {ref!r} stays zero")}
        if declared is True:
            raise DataValidationError(str(path), f"declared event-free ({field_ref}) but the perforation column marks sample {int(marked[0])}",
                                      rec_id, ref)
        index = int(marked[0])
        if index == 0:
            raise DataValidationError(str(path), "perforation marked at the first sample: nothing before it", rec_id, ref)
        lo = max(0, index - max(1, int(round(det.window_ms * rate / 1000))))
        f_p = float(np.max(channels["force"][lo:index]))
        return {**info, "perforated": True, "f_p": f_p, "perforation_index": index, "perforation_source": "column",
                "perforation_reason": f"first non-zero sample of column {ref!r}"}
    if declared is True:
        return {**info, **_event_free(n, "none_declared", f"metadata field {field_ref!r} = {declared_value!r} (an event_free_values entry)")}
    if det.choose == "none":
        if declared is False:
            raise DataValidationError(str(path), f"declared with an event ({field_ref}) but detection is off (detection.choose=none) and "
                                      "no perforation column is mapped", rec_id, field_ref)
        return {**info, **_event_free(n, "none_declared", "detection off (importer.settings.detection.choose=none) and no perforation column")}
    events = detect_events(channels["force"], channels["depth"], rate, det)
    tears = [e for e in events if not e.release]
    info.update(candidate_events=len(tears), releases_rejected=len(events) - len(tears))
    t = channels["time"]
    if not tears:
        why = (f"no force drop of {det.drop_fraction:.0%} of a peak >= max({det.min_peak_N} N, {det.min_peak_fraction:.0%} of the trace's "
               f"largest force) within {det.window_ms} ms while the displacement advances or holds")
        if info["releases_rejected"]:
            why += f"; {info['releases_rejected']} drop(s) rejected as releases (displacement retracted)"
        if det.require_event or declared is False:
            what = "declared with an event" if declared is False else "detection.require_event is true"
            raise DataValidationError(str(path), f"no perforation found ({what}): {why} (map a 'perforation' column or adjust "
                                      "importer.settings.detection)", rec_id, str(cfg.columns["force"]))
        return {**info, **_event_free(n, "none_detected", why)}
    chosen = tears[0] if det.choose == "first" else max(tears, key=lambda e: e.drop_N)
    if len(tears) > 1:
        at = ", ".join(f"{t[e.index - 1]:.3f} s ({e.f_p:.2f} N)" for e in tears[:10])
        info["detection_warning"] = (f"{len(tears)} candidate events at {at}{' ...' if len(tears) > 10 else ''}; chose the {det.choose} "
                                     f"at {t[chosen.index - 1]:.3f} s (importer.settings.detection.choose; or map a perforation column)")
        log.warning("file '%s': recording '%s': %s", path, rec_id, info["detection_warning"])
    reason = f"{det.choose} of {len(tears)} drop(s) while the displacement advances or holds"
    if info["releases_rejected"]:
        reason += f"; {info['releases_rejected']} release(s) rejected"
    return {**info, "perforated": True, "f_p": chosen.f_p, "perforation_index": chosen.index, "perforation_source": "detected",
            "perforation_reason": reason}


def read_demonstration(path: str | Path, cfg: PerforationImportConfig, rec_id: str,
                       meta: dict[str, Any] | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """One file -> (store channels, manifest fields about the perforation). ``meta``: the recording's
    metadata so far (file-name fields, defaults), read for ``cfg.declared_field``."""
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
    declared = declared_event_free(meta or {}, cfg)
    event = _locate_event(path, cfg, rec_id, channels, raw.get("perforation"), rate, declared, (meta or {}).get(cfg.declared_field))
    if event["perforated"] and not event["f_p"] > 0:
        raise DataValidationError(str(path), f"force at perforation is {event['f_p']} N (must be positive)", rec_id, str(cfg.columns["force"]))
    info = {**event, "sample_rate_hz": round(rate, 3), "depth_unit": cfg.depth_unit, "duration_s": float(channels["time"][-1])}
    return channels, info


def recording_id(fields: dict[str, Any], cfg: PerforationImportConfig, pattern_groups: Sequence[str]) -> str:
    """``cfg.id_format`` filled from the metadata, or by default ``<operator>-D<demonstration:03d>``
    followed by ``-<value>`` of every other named group of the file-name pattern (so tissue / speed
    fields keep ids apart)."""
    return compose_id(fields, cfg.id_format, "{operator}-D{demonstration:03d}", ("operator", "demonstration"), pattern_groups)


def _file_meta(f: Path, cfg: PerforationImportConfig, groups: Sequence[str]) -> tuple[str, dict[str, Any]]:
    meta: dict[str, Any] = dict(cfg.defaults)
    meta.update(filename_fields(f, cfg.filename_pattern))
    try:
        meta["demonstration"] = int(meta.get("demonstration", 0))
    except (TypeError, ValueError):
        raise DataValidationError(str(f), f"demonstration {meta['demonstration']!r} from the file name is not an integer "
                                  f"(filename_pattern {cfg.filename_pattern!r})", field="demonstration") from None
    try:
        rid = recording_id(meta, cfg, groups)
    except (KeyError, ValueError, IndexError) as exc:
        raise DataValidationError(str(f), f"cannot make the recording id from id_format {cfg.id_format!r} and fields {sorted(meta)}: {exc!r}",
                                  field="id_format") from None
    return rid, meta


def import_demonstrations(files: str | Path | Sequence[str | Path], out_path: str | Path, cfg: PerforationImportConfig,
                          exclude: str | Sequence[str] | None = None) -> Path:
    """Import every file matching ``files`` (a glob, or a list of globs / paths) and none of
    ``exclude`` into one store."""
    patterns = as_patterns(files)
    for p in patterns:
        if not glob.has_magic(p) and not Path(p).is_file():
            raise DataValidationError(p, "no such file (importer.files: a glob or a list of globs / paths)")
    try:
        selected = select_files(patterns, exclude)
    except FileNotFoundError as exc:
        raise DataValidationError(str(patterns), str(exc)) from None
    groups = list(re.compile(cfg.filename_pattern).groupindex)
    planned = [(f, *_file_meta(f, cfg, groups)) for f in selected]
    unique_ids((rid, f) for f, rid, _ in planned)  # a clash names both source files before anything is read
    sources: dict[str, int] = {}
    with StoreWriter(out_path, PERFORATION_SCHEMA) as writer:
        for f, rid, meta in planned:
            channels, info = read_demonstration(f, cfg, rid, meta)
            meta.update(info)
            meta["source"] = str(f)
            writer.add(rid, channels, meta, rates={k: info["sample_rate_hz"] for k in channels})
            sources[info["perforation_source"]] = sources.get(info["perforation_source"], 0) + 1
    log.info("perforation import: %d recordings by perforation_source %s", len(planned), dict(sorted(sources.items())))
    return Path(out_path)


def import_from_config(cfg: DictConfig) -> Path:
    """The import of ``python -m datasets.import_recordings`` (``cfg.importer``: files, exclude, out, settings)."""
    files = cfg.importer.files
    files = list(files) if not isinstance(files, str) else files
    exclude = cfg.importer.get("exclude")
    exclude = list(exclude) if exclude is not None and not isinstance(exclude, str) else exclude
    return import_demonstrations(files, cfg.importer.out, PerforationImportConfig.from_config(cfg.importer.settings), exclude)
