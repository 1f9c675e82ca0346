"""The repository's own top-level packages win over installed ones, and no code needs pkg_resources."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_datasets_resolves_to_this_repository():
    import datasets
    import models
    import pipelines

    for mod in (datasets, models, pipelines):
        assert Path(mod.__file__).resolve().parent.parent == ROOT, mod.__file__
    assert datasets.SURGFORCE_PACKAGE == "datasets"


def test_no_pkg_resources_import():
    offenders = [
        str(p) for p in ROOT.rglob("*.py")
        if ".venv" not in p.parts and ("import pkg_resources" in p.read_text() or "from pkg_resources" in p.read_text())
        and p.name != "test_layout.py"
    ]
    assert offenders == []
