"""The experiment list and the places that name experiments agree: every experiment a DVC pipeline
(``dvc.yaml``, ``studies/dvc.yaml``) trains or a dataset config reports is a file of
``conf/experiment``; the recipes table of the docs (``docs/running.md``) names every one of them, and
every ``experiment=`` it gives exists."""

from __future__ import annotations

import re

import yaml

from tests.conftest import ROOT

EXPERIMENTS = {p.stem for p in (ROOT / "conf" / "experiment").glob("*.yaml")}


def recipes_table() -> str:
    text = (ROOT / "docs" / "running.md").read_text()
    start = text.index("## Recipes")
    end = text.find("\n## ", start + 5)
    return text[start:] if end < 0 else text[start:end]


def trained_by_pipelines() -> set[str]:
    """Experiment names in the commands and deps of both DVC pipelines (``experiment=<name>``,
    ``conf/experiment/<name>.yaml``, the names a stage loops over)."""
    out: set[str] = set()
    for f in ("dvc.yaml", "studies/dvc.yaml"):
        text = yaml.safe_dump(yaml.safe_load((ROOT / f).read_text()))
        out |= {w for w in re.findall(r"[A-Za-z0-9_]+", text) if w in EXPERIMENTS}
    return out


def reported() -> set[str]:
    out: set[str] = set()
    for p in (ROOT / "conf" / "dataset").glob("*.yaml"):
        node = yaml.safe_load(p.read_text())
        out |= set(node.get("report_experiments") or []) | {v for vs in (node.get("report_joined") or {}).values() for v in vs}
    return out


def test_every_reported_experiment_exists():
    assert reported() - EXPERIMENTS == set()
    assert reported() <= trained_by_pipelines()   # what a table reports, a pipeline trains


def test_the_recipes_table_names_every_experiment_the_pipelines_train():
    table = recipes_table()
    named = {w for w in re.findall(r"[A-Za-z0-9_]+", table) if w in EXPERIMENTS}
    assert trained_by_pipelines() - named == set()


def test_every_experiment_the_recipes_give_exists():
    table = recipes_table()
    given = set(re.findall(r"experiment=([A-Za-z0-9_]+)", table))
    for each in re.findall(r"experiment=<each of ([^>]+)>", table):
        given |= {e.strip() for e in each.split(",")}
    assert given and given - EXPERIMENTS == set()
