"""Which raw files an importer reads and what their names say: a list of globs with excludes, named
fields of the file name (operator, trial, tissue, speed, ...) for the manifest, and recording ids
that must be unique, a clash naming both source files."""

from __future__ import annotations

import fnmatch
import glob
import re
from collections.abc import Iterable, Sequence
from pathlib import Path

from core.errors import ConfigError, DataValidationError, MissingFileError


def as_patterns(value: str | Iterable[str] | None) -> list[str]:
    """A glob or a list of globs (a Hydra list, a comma-free string) as a list of strings."""
    if value is None:
        return []
    if isinstance(value, (str, Path)):
        return [str(value)]
    return [str(v) for v in value]


def select_files(patterns: str | Sequence[str], exclude: str | Sequence[str] | None = None) -> list[Path]:
    """Sorted unique files matching any of ``patterns`` (globs, ``**`` recursive) and none of
    ``exclude`` (globs matched against the whole path and against the file name). Raises
    ``FileNotFoundError`` naming the patterns when nothing is left."""
    pats, excl = as_patterns(patterns), as_patterns(exclude)
    if not pats:
        raise ConfigError("no file patterns given (importer.files: a glob or a list of globs)")
    found: set[Path] = set()
    for pat in pats:
        found.update(Path(f) for f in glob.glob(pat, recursive=True) if Path(f).is_file())
    kept = sorted(f for f in found if not any(fnmatch.fnmatch(str(f), e) or fnmatch.fnmatch(f.name, e) for e in excl))
    if not kept:
        why = f" ({len(found)} matched, all excluded by {excl})" if found else ""
        raise MissingFileError(f"no files match importer.files={pats}{why}")
    return kept


def filename_fields(path: str | Path, pattern: str, required: Sequence[str] = ()) -> dict[str, str]:
    """The named groups of ``pattern`` (a regex searched in the file's stem), e.g.
    ``(?P<operator>[^_]+)_(?P<tissue>T\\d+)_(?P<speed>\\w+)``; every group becomes a manifest column.
    A name that does not match, or a pattern without a ``required`` group, is refused."""
    regex = re.compile(pattern)
    missing = [g for g in required if g not in regex.groupindex]
    if missing:
        raise ConfigError(f"filename_pattern {pattern!r} has no group(s) {missing} (named groups: {list(regex.groupindex)})")
    m = regex.search(Path(path).stem)
    if m is None:
        raise DataValidationError(str(path), f"file name does not match filename_pattern {pattern!r}", field="filename")
    return {k: v for k, v in m.groupdict().items() if v is not None}


def unique_ids(ids_and_files: Iterable[tuple[str, str | Path]]) -> dict[str, Path]:
    """Recording id -> source file, refusing an id made from two files (naming both)."""
    seen: dict[str, Path] = {}
    for rid, f in ids_and_files:
        if rid in seen:
            raise DataValidationError(str(f), f"recording id '{rid}' is also made from '{seen[rid]}': make the ids unique "
                                      "(a filename_pattern with more fields, or an id column in the index)", rid, "recording_id")
        seen[rid] = Path(f)
    return seen


def distinct_labels(paths: Sequence[str | Path]) -> dict[Path, str]:
    """A short label per file for default recording ids: its stem, preceded by as many parent folder
    names (joined with '-') as it takes to tell files of the same stem apart (``lab1/index.csv`` and
    ``lab2/index.csv`` -> 'lab1-index', 'lab2-index'; a lone ``index.csv`` -> 'index')."""
    files = [Path(p).resolve() for p in paths]
    parts = {f: [*f.parent.parts[1:], f.stem] for f in files}
    labels: dict[Path, str] = {}
    for f in files:
        depth = 1
        rivals = [g for g in files if g != f]
        while depth < len(parts[f]) and any(parts[g][-depth:] == parts[f][-depth:] for g in rivals):
            depth += 1
        labels[f] = "-".join(parts[f][-depth:])
    return labels


def compose_id(fields: dict, id_format: str | None, default_format: str, key_groups: Sequence[str], pattern_groups: Sequence[str]) -> str:
    """A recording id from a file's metadata: ``id_format`` filled from ``fields`` when given, else
    ``default_format`` (e.g. ``{user}-T{trial:03d}``) followed by ``-<value>`` of every other named
    group of the file-name pattern (``pattern_groups`` not in ``key_groups``), so fields such as a
    speed or tissue keep two files' ids apart. Raises KeyError / ValueError / IndexError on a bad format."""
    if id_format:
        return id_format.format(**fields)
    extra = [str(fields[g]) for g in pattern_groups if g not in key_groups and fields.get(g) not in (None, "")]
    return "-".join([default_format.format(**fields), *extra])


def read_index(index_csv: str | Path, columns: Sequence[str], example: str = ""):
    """An importer's index CSV as a DataFrame of strings (blank cells stay ''), refused with the file
    and field named when it is missing or lacks one of ``columns`` (with ``example``, an index the
    importer reads, in the message)."""
    import pandas as pd

    index_csv = Path(index_csv)
    tail = f"; an index the importer reads:\n{example}" if example else ""
    if not index_csv.exists():
        raise DataValidationError(str(index_csv), "index file does not exist" + tail)
    index = pd.read_csv(index_csv, dtype=str, keep_default_na=False)
    for col in columns:
        if col not in index.columns:
            raise DataValidationError(str(index_csv), f"index has no column '{col}'; columns: {list(index.columns)}" + tail, field=col)
    return index
