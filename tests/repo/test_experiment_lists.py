"""The experiment list and the places that name experiments agree: ``params.yaml``'s ``train_jobs`` (the
one list of ``dvc.yaml``, whose train stage names no experiment) holds files of ``conf/experiment``, each
under its own family; every experiment a DVC pipeline trains or a dataset config reports is a file of
``conf/experiment``, and a family's tables report what the chain trains; the recipes table of the docs
(``docs/running.md``) names every one of them, and every ``experiment=`` it gives exists."""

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


def train_jobs() -> dict[str, list[str]]:
    """family -> the experiments of its jobs in ``params.yaml`` (a job ``a,b`` is two)."""
    jobs = yaml.safe_load((ROOT / "params.yaml").read_text())["train_jobs"]
    return {fam: [e for j in js for e in j.split(",")] for fam, js in jobs.items()}


def trained_by_pipelines() -> set[str]:
    """The experiments of ``train_jobs`` and the names in the commands and deps of both DVC pipelines
    (``experiment=<name>``, ``conf/experiment/<name>.yaml``, the names a stage loops over)."""
    out = {e for es in train_jobs().values() for e in es}
    for f in ("dvc.yaml", "studies/dvc.yaml"):
        text = yaml.safe_dump(yaml.safe_load((ROOT / f).read_text()))
        out |= {w for w in re.findall(r"[A-Za-z0-9_]+", text) if w in EXPERIMENTS}
    return out


def experiment_family(name: str) -> str:
    """The family an experiment file builds on: its ``base/<family>`` default (conf/experiment/base/), or
    the dataset it selects (``override /dataset: <family>``)."""
    node = yaml.safe_load((ROOT / "conf" / "experiment" / f"{name}.yaml").read_text()) or {}
    for d in node.get("defaults") or []:
        if isinstance(d, str) and d.startswith("base/"):
            return d.removeprefix("base/")
        if isinstance(d, dict) and "override /dataset" in d:
            return str(d["override /dataset"])
    return "?"


def test_train_jobs_are_experiment_files_of_their_own_family():
    jobs = train_jobs()
    assert set(jobs) == {p.stem for p in (ROOT / "conf" / "dataset").glob("*.yaml")}   # every family trains in the chain
    for fam, exps in jobs.items():
        assert exps and len(exps) == len(set(exps)), fam
        assert set(exps) <= EXPERIMENTS, set(exps) - EXPERIMENTS
        assert {e: experiment_family(e) for e in exps} == {e: fam for e in exps}


def test_dvc_yaml_trains_from_train_jobs_alone():
    stage = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"]["train"]
    assert stage["foreach"] == "${train_jobs}"
    assert "train_jobs.${key}" in stage["do"]["params"]
    text = yaml.safe_dump(stage)
    assert not {w for w in re.findall(r"[A-Za-z0-9_]+", text) if w in EXPERIMENTS}   # the list is params.yaml's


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
