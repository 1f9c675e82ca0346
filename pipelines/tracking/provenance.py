"""Where a report folder's tables came from: the runs' ids, commits and config hashes, kept beside
the DVC outputs so a rerun writes the same bytes."""

from __future__ import annotations

from pathlib import Path

from pipelines.tracking.client import COMMIT_TAG, HASH_TAG, SIZE_TAG
from pipelines.tracking.queries import ExperimentRuns

PROVENANCE_DIR = "provenance"   # beside the report folders: the run ids and commits a folder's tables came from


def provenance_path(out_dir: str | Path) -> Path:
    """``<reports>/provenance/<folder>.md`` for the report folder ``<reports>/<folder>``: outside every
    DVC output, so the run ids and the commit (new on every rerun, in every checkout) never change a
    hashed file, and a fresh-clone ``dvc repro`` leaves ``dvc.lock`` as it was."""
    out_dir = Path(out_dir)
    return out_dir.parent / PROVENANCE_DIR / f"{out_dir.name}.md"


def provenance_note(experiments: list[ExperimentRuns], out_dir: str | Path) -> str:
    """A table footnote's sentence: the data size of the runs and where their run ids and commit are
    listed (``provenance_path``; kept out of the table so a rerun writes the same bytes)."""
    if not experiments:
        return ""
    sizes = sorted({str(e.parent.data.tags.get(SIZE_TAG, "?")) for e in experiments})
    path = provenance_path(out_dir)
    return (f"Size {', '.join(sizes)}; the runs' ids, commit and config hashes: {path.parent.name}/{path.name} "
            "beside this folder (and the mlflow store).")


def write_provenance(experiments: list[ExperimentRuns], out_dir: str | Path) -> Path:
    """``provenance_path(out_dir)``: the runs a folder's tables were built from (experiment, run id,
    size, commit, config hash, completed folds)."""
    import pandas as pd

    from core.files import atomic_write_text

    rows = [{"experiment": e.name, "run id": e.parent.info.run_id, "size": e.parent.data.tags.get(SIZE_TAG, "?"),
             "commit": e.parent.data.tags.get(COMMIT_TAG, "?"), "config hash": e.parent.data.tags.get(HASH_TAG, "?"),
             "folds": len(e.folds)} for e in experiments]
    path = provenance_path(out_dir)
    path.parent.mkdir(parents=True, exist_ok=True)
    text = (f"### The runs the tables of {Path(out_dir).name}/ were built from\n\n"
            + (pd.DataFrame(rows).to_markdown(index=False) if rows else "(none)") + "\n")
    atomic_write_text(path, text)
    return path
