"""Importer of real perforation demonstrations: delimited text or HDF5, one file per demonstration.

Each file holds time, tip force and the pushing depth (or another displacement such as a jaw angle),
optionally the robot's velocity and a perforation marker. Columns (text: names, or 0-based indices
without a header; HDF5: dataset paths), units and scale factors come from the config
(``conf/importer/perforation.yaml``); the text layout (delimiter incl. 'whitespace', comment lines,
a trailing character, header) is the shared ``datasets.store.tabular.TextFormat``. Files are chosen
by a list of globs with excludes (``datasets.store.files.select_files``); every named group of the
file-name pattern becomes a manifest column (operator, demonstration, tissue, speed, ...) and a
recording id made from two files is refused naming both.

A recording may hold many attempts (squeeze or push cycles of the instrument, of which only the
last may end in a cut-through) and need not contain a perforation at all (no tissue, or the tissue
was not cut through). The importer

1. estimates the displacement's quantisation step (``depth_step`` in the manifest, in
   ``depth_unit``: 0.25 for a jaw angle logged in counts of 0.25 deg; ``datasets.perforation.attempts``);
2. cuts the recording into attempts from the displacement (``importer.settings.attempts``; cycles
   that rise and fall by ``min_excursion`` of the displacement range, or ``min_excursion_abs``, never
   less than ``min_steps`` steps; ``segment: false`` keeps the whole recording as one attempt). The
   store gets an ``attempt`` channel (1-based id of each sample's attempt; negative: an attempt
   excluded for saturation) and the manifest ``n_attempts``;
3. finds the force drops of every attempt (``detect_events``) and decides the perforation;
4. looks for a clipping force sensor (``importer.settings.saturation``) and refuses, marks or
   excludes the clipped attempts (``saturation_action`` and the clipped samples, share and time
   ranges in the manifest);
5. writes one row per attempt to the import report ``<out>.attempts.csv`` beside the store (its
   span, peak force, tears and releases, the event, clipped samples, whether it is excluded).

The manifest says for each recording whether it has a perforation (``perforated``), in which
attempt (``perforation_attempt``, 1-based), how that was decided (``perforation_source``) and why
(``perforation_reason``):

- ``column``: the mapped marker column's first non-zero sample is the first one after the tear;
- ``none_marker``: the marker column is mapped and stays zero (an event-free recording);
- ``none_declared``: a metadata field (``declared_field``, from the file name or ``defaults``) has
  one of ``event_free_values`` (e.g. ``O1_3_intact.csv``), the attempt field (``attempt_field``)
  says ``none``, or detection is off (``choose: none``);
- ``detected``: found from the force drop (``detect_events``): a drop of ``drop_fraction`` of the
  peak within ``window_ms`` that counts only while the displacement advances or holds (a drop while
  the tool retracts / the jaws open by more than the release tolerance is a release, not a tear),
  from a peak of at least ``min_peak_N`` and ``min_peak_fraction`` of its attempt's largest force.
  ``choose``: ``last`` (default) takes the largest tear of the final attempt (the last one whose
  force reaches ``min_peak_N``: a cycle after the cut that touches nothing does not count) and
  ignores tear-like drops of earlier attempts (counted in ``events_elsewhere``, with a warning);
  ``first`` / ``largest`` take the first / largest tear of any attempt. A file-name field
  ``attempt_field`` (default ``event_attempt``) may name the attempt that ends in the cut-through
  (1-based, negative from the end, ``last``) or ``none``: every other attempt is declared event-free;
  several candidates give a warning, kept in ``detection_warning``;
- ``none_detected``: no candidate qualifies (``perforation_reason`` counts the rejected releases);
  with ``require_event: true`` (or a declaration that the recording has an event) this is an error.

The release tolerance (``release_tolerance`` in the manifest, displacement unit) is the largest of
``retract_fraction`` x the recording's displacement range, ``retract_tolerance`` (physical, when
set) and ``retract_steps`` quantisation steps, so one count of a quantised jaw signal opening never
turns a tear into a release.

An event-free recording has ``f_p`` null and ``perforation_index`` = its sample count (every sample
is "before perforation"). Nothing is written unless every file passes.

Where the issue left it open (the choices, also in docs/families/perforation.md): the final attempt is the last one
whose force reaches ``min_peak_N``; the peak floor is relative to the attempt's largest force (with
``segment: false`` the recording's, as before attempts); a saturated attempt that holds the
perforation before its tear has an unknown f_p: ``exclude`` refuses it (``mark`` keeps it with
``f_p_clipped`` true); with ``exclude`` only clipping before the perforation excludes an attempt
(later samples are never used); the clipping level is the recording's largest force unless
``saturation.level_N`` gives the sensor's range (a natural plateau at the exact maximum for
``min_run_ms`` also reads as clipping, so give the range when the force is coarsely quantised).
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
import pandas as pd
from omegaconf import DictConfig
from scipy.ndimage import median_filter

from core.errors import ConfigError, DataValidationError, UnknownNameError
from core.files import atomic_write_text
from datasets.perforation.attempts import AttemptSegmentation, Saturation, attempt_of, quantisation_step, saturation_runs, segment_attempts
from datasets.perforation.schema import PERFORATION_SCHEMA
from datasets.store.files import as_patterns, compose_id, filename_fields, select_files, unique_ids
from datasets.store.tabular import TIME_SCALE, DelimitedTable, TextFormat
from datasets.store.writer import StoreWriter

log = logging.getLogger(__name__)

CHOICES = ("last", "first", "largest", "none")
DEFAULT_EVENT_FREE_VALUES = ("no", "none", "false", "0", "intact", "nocut", "no_cut", "notissue", "no_tissue", "event_free")
LAST_ATTEMPT_VALUES = ("last", "final")


@dataclass
class DropDetection:
    """Perforation = the peak before a force drop of at least ``drop_fraction`` of the peak within
    ``window_ms``, on the force median-filtered over ``median_samples``, while the displacement
    advances or holds: over the drop it may retract by at most the release tolerance, the largest of
    ``retract_fraction`` x the recording's displacement range, ``retract_tolerance`` (displacement
    unit, null: unused) and ``retract_steps`` quantisation steps of the displacement
    (``advance_sign`` -1 for a displacement that decreases as the tool pushes in or the jaws close).
    The peak must reach ``min_peak_N`` (N) and ``min_peak_fraction`` of the largest (filtered) force
    of its attempt. ``choose``: last (the largest tear of the final attempt) | first | largest (of
    any attempt) | none (no detection: a recording without a marker or declaration has no event).
    ``require_event``: a recording where nothing qualifies is an error instead of event-free."""

    drop_fraction: float = 0.5
    window_ms: float = 20.0
    min_peak_N: float = 0.5
    min_peak_fraction: float = 0.5
    median_samples: int = 5
    retract_fraction: float = 0.02
    retract_steps: float = 3.0
    retract_tolerance: float | None = None
    advance_sign: float = 1.0
    choose: str = "last"
    require_event: bool = False

    def __post_init__(self) -> None:
        if self.choose not in CHOICES:
            raise ConfigError(f"importer.settings.detection.choose must be one of {', '.join(CHOICES)}, got {self.choose!r}")
        if self.advance_sign not in (1, -1, 1.0, -1.0):
            raise ConfigError(f"importer.settings.detection.advance_sign must be 1 or -1, got {self.advance_sign!r}")
        if float(self.retract_steps) < 0 or (self.retract_tolerance is not None and float(self.retract_tolerance) < 0):
            raise ConfigError("importer.settings.detection.retract_steps and retract_tolerance must be >= 0")

    def release_tolerance(self, span: float, step: float) -> float:
        """The retraction (displacement unit) above which a drop is a release, for a recording of
        displacement range ``span`` quantised at ``step``."""
        physical = float(self.retract_tolerance) if self.retract_tolerance is not None else 0.0
        return max(float(self.retract_fraction) * float(span), physical, float(self.retract_steps) * float(step))


@dataclass(frozen=True)
class DropEvent:
    """One candidate drop: ``index`` = first sample after the peak, ``f_p`` the filtered peak (N),
    ``drop_N`` the fall within the window, ``retraction`` the largest retraction of the displacement
    over the drop (displacement unit, >= 0), ``release`` whether it disqualifies the drop,
    ``attempt`` the 0-based attempt of its peak."""

    index: int
    f_p: float
    drop_N: float
    retraction: float
    release: bool
    attempt: int = 0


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
    column_names: list[str] | None = None   # names of a headerless file's columns (``columns`` then maps them by name)
    allow_truncated_last_line: bool = False  # a cut-off last line (no line end, too few fields): refused with its line number, or dropped (warned)
    time_format: str = "s"        # s | ms | us, or a strftime pattern (text only)
    force_scale: float = 1.0      # multiply to get N
    depth_scale: float = 1.0      # multiply to get the displacement unit below
    depth_unit: str = "mm"
    velocity_scale: float = 1.0   # multiply to get depth_unit per second
    filename_pattern: str = r"(?P<operator>[^_]+)_(?P<demonstration>\d+)"
    id_format: str | None = None  # e.g. "{operator}-{tissue}-D{demonstration:03d}"; None: see ``recording_id``
    defaults: dict[str, Any] = field(default_factory=lambda: {"operator": "O1"})
    declared_field: str = "perforated"  # metadata field that declares a recording with / without an event
    attempt_field: str = "event_attempt"  # metadata field naming the attempt that ends in the cut-through (or none)
    event_free_values: tuple[str, ...] = DEFAULT_EVENT_FREE_VALUES
    attempts: AttemptSegmentation = field(default_factory=AttemptSegmentation)
    detection: DropDetection = field(default_factory=DropDetection)
    saturation: Saturation = field(default_factory=Saturation)

    @classmethod
    def from_config(cls, cfg) -> "PerforationImportConfig":
        from omegaconf import DictConfig, OmegaConf

        data = OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)
        for key, kind in (("detection", DropDetection), ("attempts", AttemptSegmentation), ("saturation", Saturation)):
            sub = dict(data.get(key) or {})
            unknown = sorted(set(sub) - set(kind.__dataclass_fields__))
            if unknown:
                raise UnknownNameError(f"unknown importer.settings.{key} setting(s) {unknown}; valid: {', '.join(kind.__dataclass_fields__)}")
            data[key] = kind(**sub)
        if data.get("event_free_values") is not None:
            data["event_free_values"] = tuple(str(v).lower() for v in data["event_free_values"])
        unknown = sorted(set(data) - set(cls.__dataclass_fields__))
        if unknown:
            raise UnknownNameError(f"unknown perforation importer setting(s) {unknown}; valid: {', '.join(cls.__dataclass_fields__)}")
        return cls(**data)

    @property
    def text(self) -> TextFormat:
        return TextFormat(self.delimiter, self.header, self.comment, self.strip_trailing or "",
                          column_names=tuple(self.column_names) if self.column_names else None,
                          allow_truncated_last_line=bool(self.allow_truncated_last_line))


def detect_events(force_N: np.ndarray, depth: np.ndarray | None, sample_rate_hz: float, det: DropDetection,
                  attempts: Sequence[tuple[int, int]] | None = None, depth_step: float | None = None) -> list[DropEvent]:
    """Every drop of the trace that qualifies by size and peak (tears and releases), in time order.

    force_N, depth: (T,) in N and the displacement unit; depth None skips the release test.
    ``attempts``: [(start, end)] sample ranges (default: the whole trace is one attempt): the peak
    floor is relative to each attempt's largest force and a drop belongs to the attempt of its peak.
    ``depth_step``: the displacement's quantisation step (default: estimated, ``quantisation_step``).
    Samples whose next ``window_ms`` fall by ``drop_fraction`` of their force are grouped into one
    drop when less than a window apart; its peak is the highest force in the window before the
    steepest fall."""
    raw = np.asarray(force_N, dtype=float)
    n = len(raw)
    if n < 2:
        return []
    bounds = list(attempts) if attempts else [(0, n)]
    m = max(1, int(det.median_samples))
    f = median_filter(raw, size=m, mode="nearest")
    w = max(1, int(round(det.window_ms * sample_rate_hz / 1000)))
    pad = np.concatenate([f[1:], np.full(w, np.inf)])
    ahead = np.lib.stride_tricks.sliding_window_view(pad, w)[:n].min(axis=1)  # lowest force in the next w samples
    drop = f - ahead
    floor = np.empty(n)
    which = np.empty(n, dtype=np.int64)
    for k, (s, e) in enumerate(bounds):
        floor[s:e] = max(float(det.min_peak_N), float(det.min_peak_fraction) * float(np.max(f[s:e]))) if e > s else np.inf
        which[s:e] = k
    ok = (f >= floor) & (drop >= det.drop_fraction * f) & np.isfinite(ahead)
    idx = np.flatnonzero(ok)
    if len(idx) == 0:
        return []
    x = None
    if depth is not None:
        x = median_filter(np.asarray(depth, dtype=float), size=m, mode="nearest") * float(det.advance_sign)
        step = quantisation_step(depth) if depth_step is None else float(depth_step)
        tolerance = det.release_tolerance(float(np.ptp(x)) if len(x) else 0.0, step)
    groups = np.split(idx, np.flatnonzero((np.diff(idx) > w) | (np.diff(which[idx]) != 0)) + 1)
    events = []
    for g in groups:
        i = int(g[np.argmax(drop[g])])
        lo = max(int(bounds[which[i]][0]), i - w)
        peak_med = lo + int(np.argmax(f[lo : i + 1]))
        a, b = max(0, peak_med - m), min(n, peak_med + m + 1)
        peak = a + int(np.argmax(raw[a:b]))  # the median filter rounds the edge off: the raw maximum next to it
        end = min(n, i + 1 + w)
        trough = i + 1 + int(np.argmin(f[i + 1 : end])) if i + 1 < end else i
        retraction = 0.0
        if x is not None:
            retraction = float(max(0.0, x[peak_med] - np.min(x[peak_med : trough + 1])))
        release = x is not None and retraction > tolerance
        events.append(DropEvent(peak + 1, float(f[peak_med]), float(drop[i]), retraction, bool(release), int(which[peak_med])))
    return events


def choose_tear(tears: Sequence[DropEvent], choose: str) -> DropEvent:
    """The first tear (``first``), else the one with the largest drop."""
    return tears[0] if choose == "first" else max(tears, key=lambda e: e.drop_N)


def detect_perforation(force_N: np.ndarray, sample_rate_hz: float, det: DropDetection, depth: np.ndarray | None = None,
                       attempts: Sequence[tuple[int, int]] | None = None) -> tuple[int, float] | None:
    """(perforation_index, f_p) of the chosen tear (``det.choose``; ``last``: of the final attempt),
    or None when no drop qualifies. perforation_index is the first sample after the peak; f_p the
    (median-filtered) peak force. Without ``attempts`` the trace is one attempt."""
    tears = [e for e in detect_events(force_N, depth, sample_rate_hz, det, attempts) if not e.release]
    if det.choose == "last":
        final = final_attempt(np.asarray(force_N, dtype=float), attempts, det.min_peak_N) if attempts else 0
        tears = [e for e in tears if e.attempt == final]
    if not tears or det.choose == "none":
        return None
    e = choose_tear(tears, det.choose)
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


def declared_attempt(path: Path, meta: dict[str, Any], cfg: PerforationImportConfig, rec_id: str, n_attempts: int) -> int | str | None:
    """The attempt the metadata field ``cfg.attempt_field`` names: its 0-based index (the field is
    1-based, negative counts from the end), ``"last"`` (last / final: the final attempt), ``"none"``
    (an ``event_free_values`` entry: no attempt ends in a cut-through) or None (nothing declared)."""
    value = meta.get(cfg.attempt_field)
    if value is None or str(value).strip() == "":
        return None
    text = str(value).strip().lower()
    if text in LAST_ATTEMPT_VALUES:
        return "last"
    if text in cfg.event_free_values:
        return "none"
    try:
        k = int(text)
    except ValueError:
        raise DataValidationError(str(path), f"{cfg.attempt_field} = {value!r} is neither an attempt number (1-based, negative from the "
                                  f"end), 'last', nor one of event_free_values", rec_id, cfg.attempt_field) from None
    index = k - 1 if k > 0 else n_attempts + k
    if k == 0 or not 0 <= index < n_attempts:
        raise DataValidationError(str(path), f"{cfg.attempt_field} = {value!r} but the recording has {n_attempts} attempt(s) "
                                  "(importer.settings.attempts; attempts are numbered from 1)", rec_id, cfg.attempt_field)
    return index


def final_attempt(force_N: np.ndarray, attempts: Sequence[tuple[int, int]], min_peak_N: float) -> int:
    """0-based index of the final attempt: the last one whose force reaches ``min_peak_N`` (a cycle
    after the cut that loads nothing is not an attempt at the tissue); the last one if none does."""
    loaded = [k for k, (s, e) in enumerate(attempts) if e > s and float(np.max(force_N[s:e])) >= float(min_peak_N)]
    return loaded[-1] if loaded else len(attempts) - 1


def _event_free(n: int, source: str, reason: str) -> dict[str, Any]:
    return {"perforated": False, "f_p": None, "perforation_index": int(n), "perforation_attempt": None, "perforation_source": source,
            "perforation_reason": reason}


def _times(t: np.ndarray, runs: Sequence[tuple[int, int]], limit: int = 10) -> str:
    """Time ranges of sample runs, e.g. '1.204-1.231 s; 3.010-3.022 s'."""
    text = "; ".join(f"{t[s]:.3f}-{t[e - 1]:.3f} s" for s, e in runs[:limit])
    return text + (f"; ... ({len(runs)} runs)" if len(runs) > limit else "")


def _locate_event(path: Path, cfg: PerforationImportConfig, rec_id: str, channels: dict[str, np.ndarray], marker: np.ndarray | None,
                  rate: float, declared: bool | None, declared_value: Any, attempts: list[tuple[int, int]], events: list[DropEvent],
                  target: int | str | None) -> dict[str, Any]:
    """The manifest fields about the perforation: perforated, f_p, perforation_index, perforation_attempt,
    _source, _reason, candidate_events, releases_rejected, events_elsewhere, detection_warning.
    ``target``: the declared attempt (``declared_attempt``)."""
    n, det = len(channels["force"]), cfg.detection
    info: dict[str, Any] = {"candidate_events": 0, "releases_rejected": 0, "events_elsewhere": 0, "detection_warning": ""}
    field_ref, attempt_ref = cfg.declared_field, cfg.attempt_field
    if declared is True and isinstance(target, int):
        raise DataValidationError(str(path), f"declared event-free ({field_ref} = {declared_value!r}) but {attempt_ref} names attempt "
                                  f"{target + 1} as the cut-through", rec_id, attempt_ref)
    if declared is False and target == "none":
        raise DataValidationError(str(path), f"declared with an event ({field_ref} = {declared_value!r}) but {attempt_ref} says no attempt "
                                  "ends in a cut-through", rec_id, attempt_ref)
    final = final_attempt(channels["force"], attempts, det.min_peak_N)
    if marker is not None:
        ref = str(cfg.columns["perforation"])
        marked = np.flatnonzero(marker != 0)
        if len(marked) == 0:
            if declared is False or isinstance(target, int):
                raise DataValidationError(str(path), f"declared with an event ({field_ref if declared is False else attempt_ref}) but the "
                                          "perforation column has no non-zero sample", rec_id, ref)
            return {**info, **_event_free(n, "none_marker", f"perforation column {ref!r} stays zero")}
        if declared is True or target == "none":
            raise DataValidationError(str(path), f"declared event-free ({field_ref if declared is True else attempt_ref}) but the perforation "
                                      f"column marks sample {int(marked[0])}", rec_id, ref)
        index = int(marked[0])
        if index == 0:
            raise DataValidationError(str(path), "perforation marked at the first sample: nothing before it", rec_id, ref)
        k = attempt_of(index - 1, attempts)
        if isinstance(target, int) and k != target:
            raise DataValidationError(str(path), f"{attempt_ref} declares attempt {target + 1} but the perforation column marks sample "
                                      f"{index}, in attempt {k + 1} of {len(attempts)}", rec_id, ref)
        lo = max(0, index - max(1, int(round(det.window_ms * rate / 1000))))
        f_p = float(np.max(channels["force"][lo:index]))
        return {**info, "perforated": True, "f_p": f_p, "perforation_index": index, "perforation_attempt": k + 1,
                "perforation_source": "column", "perforation_reason": f"first non-zero sample of column {ref!r}"}
    if declared is True:
        return {**info, **_event_free(n, "none_declared", f"metadata field {field_ref!r} = {declared_value!r} (an event_free_values entry)")}
    if target == "none":
        return {**info, **_event_free(n, "none_declared", f"metadata field {attempt_ref!r} says no attempt ends in a cut-through")}
    if det.choose == "none":
        if declared is False or isinstance(target, int):
            raise DataValidationError(str(path), f"declared with an event ({field_ref if declared is False else attempt_ref}) but detection is "
                                      "off (detection.choose=none) and no perforation column is mapped", rec_id, field_ref)
        return {**info, **_event_free(n, "none_declared", "detection off (importer.settings.detection.choose=none) and no perforation column")}
    tears = [e for e in events if not e.release]
    if isinstance(target, int):
        eligible, where = {target}, f"attempt {target + 1} of {len(attempts)} (declared by {attempt_ref})"
    elif det.choose == "last" or target == "last":
        eligible, where = {final}, f"the final attempt ({final + 1} of {len(attempts)})"
    else:
        eligible, where = set(range(len(attempts))), f"any of {len(attempts)} attempt(s)"
    chosen_from = [e for e in tears if e.attempt in eligible]
    elsewhere = [e for e in tears if e.attempt not in eligible]
    info.update(candidate_events=len(chosen_from), releases_rejected=len(events) - len(tears), events_elsewhere=len(elsewhere))
    t = channels["time"]
    warnings = []
    if elsewhere:
        at = ", ".join(f"{t[e.index - 1]:.3f} s (attempt {e.attempt + 1}, {e.f_p:.2f} N)" for e in elsewhere[:10])
        warnings.append(f"{len(elsewhere)} tear-like drop(s) outside {where} not taken: {at}{' ...' if len(elsewhere) > 10 else ''} "
                        f"(importer.settings.detection.choose={det.choose}; only the final attempt may end in a cut-through)")
    if not chosen_from:
        why = (f"no force drop of {det.drop_fraction:.0%} of a peak >= max({det.min_peak_N} N, {det.min_peak_fraction:.0%} of its attempt's "
               f"largest force) within {det.window_ms} ms while the displacement advances or holds, in {where}")
        if info["releases_rejected"]:
            why += f"; {info['releases_rejected']} drop(s) rejected as releases (displacement retracted)"
        if elsewhere:
            why += f"; {len(elsewhere)} tear-like drop(s) in other attempts not taken"
        if det.require_event or declared is False or isinstance(target, int):
            what = ("declared with an event" if declared is False else f"declared in {attempt_ref}" if isinstance(target, int)
                    else "detection.require_event is true")
            raise DataValidationError(str(path), f"no perforation found ({what}): {why} (map a 'perforation' column or adjust "
                                      "importer.settings.detection / attempts)", rec_id, str(cfg.columns["force"]))
        if warnings:
            info["detection_warning"] = " ".join(warnings)
            log.warning("file '%s': recording '%s': %s", path, rec_id, info["detection_warning"])
        return {**info, **_event_free(n, "none_detected", why)}
    chosen = choose_tear(chosen_from, "first" if det.choose == "first" else "largest")
    if len(chosen_from) > 1:
        at = ", ".join(f"{t[e.index - 1]:.3f} s ({e.f_p:.2f} N)" for e in chosen_from[:10])
        pick = "first" if det.choose == "first" else "largest"
        warnings.insert(0, f"{len(chosen_from)} candidate events at {at}{' ...' if len(chosen_from) > 10 else ''}; chose the {pick} "
                           f"at {t[chosen.index - 1]:.3f} s (importer.settings.detection.choose={det.choose}; or map a perforation column)")
    if warnings:
        info["detection_warning"] = " ".join(warnings)
        log.warning("file '%s': recording '%s': %s", path, rec_id, info["detection_warning"])
    reason = f"{det.choose} of {len(chosen_from)} drop(s) in {where} while the displacement advances or holds"
    if info["releases_rejected"]:
        reason += f"; {info['releases_rejected']} release(s) rejected"
    return {**info, "perforated": True, "f_p": chosen.f_p, "perforation_index": chosen.index, "perforation_attempt": chosen.attempt + 1,
            "perforation_source": "detected", "perforation_reason": reason}


def _saturation(path: Path, cfg: PerforationImportConfig, rec_id: str, channels: dict[str, np.ndarray], rate: float,
                attempts: list[tuple[int, int]], event: dict[str, Any]) -> tuple[dict[str, Any], list[int], set[int]]:
    """(manifest fields about clipping, clipped samples per attempt, 0-based attempts to exclude).
    ``refuse`` raises on any clipped run; ``exclude`` excludes the attempts clipped before the
    perforation (refusing when that is the perforating attempt: its f_p is unknown)."""
    sat, force, t = cfg.saturation, channels["force"], channels["time"]
    runs, level = saturation_runs(force, rate, sat)
    n = len(force)
    clipped = np.zeros(n, dtype=bool)
    for s, e in runs:
        clipped[s:e] = True
    per_attempt = [int(clipped[s:e].sum()) for s, e in attempts]
    total = int(clipped.sum())
    out = {"saturation_action": sat.action, "saturation_level_N": round(level, 6), "saturated_samples": total,
           "saturated_share": round(total / n, 6) if n else 0.0, "saturated_ranges": _times(t, runs), "excluded_attempts": "",
           "f_p_clipped": False}
    excluded: set[int] = set()
    if not runs:
        return out, per_attempt, excluded
    hit = [k + 1 for k, c in enumerate(per_attempt) if c]
    what = (f"force clips at {level:.4g} N (saturation): {len(runs)} run(s) of at least {sat.min_run_ms:g} ms, {total} samples "
            f"({total / n:.1%}) at {_times(t, runs)}, in attempt(s) {hit}")
    if sat.action == "refuse":
        raise DataValidationError(str(path), f"{what}; importer.settings.saturation.action=refuse (mark keeps it, exclude drops the "
                                  "clipped attempts from training and evaluation; level_N sets the sensor's range)", rec_id,
                                  str(cfg.columns["force"]))
    cut = int(event["perforation_index"])
    before = [int(clipped[s:min(e, cut)].sum()) if s < cut else 0 for s, e in attempts]
    k_event = int(event["perforation_attempt"]) - 1 if event.get("perforation_attempt") else None
    if k_event is not None and before[k_event]:
        if sat.action == "exclude":
            raise DataValidationError(str(path), f"{what}: attempt {k_event + 1}, the one that perforates, clips before its tear, so its "
                                      "force at perforation is unknown; saturation.action=exclude cannot keep it (mark keeps it with "
                                      "f_p_clipped, or leave the file out with importer.exclude)", rec_id, str(cfg.columns["force"]))
        out["f_p_clipped"] = True
    if sat.action == "exclude":
        excluded = {k for k, c in enumerate(before) if c}
        out["excluded_attempts"] = ";".join(str(k + 1) for k in sorted(excluded))
    log.warning("file '%s': recording '%s': %s (saturation.action=%s%s)", path, rec_id, what, sat.action,
                f"; excluded attempt(s) {out['excluded_attempts']}" if excluded else "; f_p is a lower bound" if out["f_p_clipped"] else "")
    return out, per_attempt, excluded


def read_demonstration(path: str | Path, cfg: PerforationImportConfig, rec_id: str,
                       meta: dict[str, Any] | None = None) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """One file -> (store channels, manifest fields about the perforation, attempts and clipping).
    ``meta``: the recording's metadata so far (file-name fields, defaults), read for
    ``cfg.declared_field`` and ``cfg.attempt_field``. The per-attempt rows of the import report are
    in the returned fields' ``"_attempt_rows"`` (popped by ``import_demonstrations``)."""
    path = Path(path)
    meta = meta or {}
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
    det = cfg.detection
    step = quantisation_step(channels["depth"])
    attempts, excursion = segment_attempts(channels["depth"], cfg.attempts, det.advance_sign, step, det.median_samples)
    force = channels["force"].astype(float)
    events = detect_events(force, channels["depth"], rate, det, attempts, step)
    target = declared_attempt(path, meta, cfg, rec_id, len(attempts))
    declared = declared_event_free(meta, cfg)
    event = _locate_event(path, cfg, rec_id, {**channels, "force": force}, raw.get("perforation"), rate, declared,
                          meta.get(cfg.declared_field), attempts, events, target)
    if event["perforated"] and not event["f_p"] > 0:
        raise DataValidationError(str(path), f"force at perforation is {event['f_p']} N (must be positive)", rec_id, str(cfg.columns["force"]))
    clip, clipped, excluded = _saturation(path, cfg, rec_id, {**channels, "force": force}, rate, attempts, event)
    ids = np.empty(n, dtype=np.int32)
    for k, (s, e) in enumerate(attempts):
        ids[s:e] = -(k + 1) if k in excluded else k + 1
    channels["attempt"] = ids
    x = channels["depth"] * float(det.advance_sign)
    tolerance = det.release_tolerance(float(np.ptp(x)), step)
    t = channels["time"]
    final = final_attempt(force, attempts, det.min_peak_N)
    rows = []
    for k, (s, e) in enumerate(attempts):
        mine = [ev for ev in events if ev.attempt == k]
        rows.append({
            "attempt": k + 1, "start_index": s, "end_index": e, "start_s": round(float(t[s]), 6), "end_s": round(float(t[e - 1]), 6),
            "peak_force_N": round(float(np.max(force[s:e])), 6), "depth_min": round(float(np.min(channels["depth"][s:e])), 6),
            "depth_max": round(float(np.max(channels["depth"][s:e])), 6), "final": k == final,
            "tears": sum(not ev.release for ev in mine), "releases": sum(ev.release for ev in mine),
            "event": event.get("perforation_attempt") == k + 1,
            "event_index": event["perforation_index"] if event.get("perforation_attempt") == k + 1 else None,
            "saturated_samples": clipped[k], "excluded": k in excluded,
        })
    info = {**event, **clip, "n_attempts": len(attempts), "attempt_excursion": round(excursion, 9), "depth_step": round(step, 9),
            "release_tolerance": round(tolerance, 9), "sample_rate_hz": round(rate, 3), "depth_unit": cfg.depth_unit,
            "duration_s": float(channels["time"][-1]), "_attempt_rows": rows}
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
    report: list[dict[str, Any]] = []
    with StoreWriter(out_path, PERFORATION_SCHEMA) as writer:
        for f, rid, meta in planned:
            channels, info = read_demonstration(f, cfg, rid, meta)
            report += [{"recording_id": rid, **row, "source": str(f)} for row in info.pop("_attempt_rows")]
            meta.update(info)
            meta["source"] = str(f)
            writer.add(rid, channels, meta, rates={k: info["sample_rate_hz"] for k in channels})
            sources[info["perforation_source"]] = sources.get(info["perforation_source"], 0) + 1
    atomic_write_text(attempt_report_path(out_path), pd.DataFrame(report).to_csv(index=False))
    log.info("perforation import: %d recordings (%d attempts; report %s) by perforation_source %s", len(planned), len(report),
             attempt_report_path(out_path), dict(sorted(sources.items())))
    return Path(out_path)


def attempt_report_path(store_path: str | Path) -> Path:
    """The import report beside a store: ``data/lab.h5`` -> ``data/lab.attempts.csv`` (one row per attempt)."""
    return Path(store_path).with_suffix(".attempts.csv")


def import_from_config(cfg: DictConfig) -> Path:
    """The import of ``python -m datasets.import_recordings`` (``cfg.importer``: files, exclude, out, settings)."""
    files = cfg.importer.files
    files = list(files) if not isinstance(files, str) else files
    exclude = cfg.importer.get("exclude")
    exclude = list(exclude) if exclude is not None and not isinstance(exclude, str) else exclude
    return import_demonstrations(files, cfg.importer.out, PerforationImportConfig.from_config(cfg.importer.settings), exclude)
