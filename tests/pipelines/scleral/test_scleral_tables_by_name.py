"""``evaluate.py dataset=scleral mode=tables name=<experiment>`` (issue 11): the tables of any
completed experiment by its name (its ``surgforce.experiment`` tag), not only the paper's list."""

from __future__ import annotations

import re

import pytest

from tests.conftest import compose_cfg, tmp_overrides


@pytest.mark.slow
def test_tables_for_a_custom_scleral_experiment_by_name(tmp_path, smoke_store):
    from pipelines.families.scleral.reports import tables_from_runs
    from pipelines.fold_loop import run_experiment

    common = ["size=smoke", f"dataset.store={smoke_store}", *tmp_overrides(tmp_path)]
    run_experiment(compose_cfg("train", ["experiment=scleral_threshold_h500", "name=my_interrogator_lab", *common]))
    comparison = tables_from_runs(compose_cfg("evaluate", ["mode=tables", "name=my_interrogator_lab", *common]))
    assert [e.strip("*") for e in comparison["experiment"]] == ["my_interrogator_lab"]   # ** marks the best row
    table = (tmp_path / "reports/my_interrogator_lab/model_comparison.md").read_text()
    assert "my_interrogator_lab" in table and "beta_react" in table
    assert not (tmp_path / "reports/my_interrogator_lab/table1_alpha_from_runs.md").exists()   # replay tables are not this experiment's
    # without the store (another machine, a cleaned data folder) the comparison table still comes from mlflow;
    # the operating-point tables, which score the saved predictions against the store's force, are left out
    (tmp_path / "reports/my_interrogator_lab/model_comparison.md").unlink()
    missing = ["size=smoke", f"dataset.store={tmp_path}/no_such_store.h5", *tmp_overrides(tmp_path)]
    again = tables_from_runs(compose_cfg("evaluate", ["mode=tables", "name=my_interrogator_lab", *missing]))
    assert again.drop(columns=[c for c in again.columns if "margin" in c.lower()]).equals(
        comparison.drop(columns=[c for c in comparison.columns if "margin" in c.lower()]))
    assert (tmp_path / "reports/my_interrogator_lab/model_comparison.md").exists()
    # the tables name the size and where the runs they read are listed (run id, size, commit: outside the
    # report folder, a DVC output, so a rerun writes the same table bytes) ...
    provenance = (tmp_path / "reports/provenance/my_interrogator_lab.md").read_text()
    run_ids = re.findall(r"\b[0-9a-f]{32}\b", provenance)
    assert len(run_ids) == 1 and "my_interrogator_lab" in provenance and "| smoke " in provenance
    assert "Size smoke; the runs' ids, commit and config hashes: provenance/my_interrogator_lab.md" in table
    assert run_ids[0] not in table and not list((tmp_path / "reports/my_interrogator_lab").glob("provenance*"))
    # ... and never fill a table of another size: a smoke run is not the default-size result
    other = [s.replace("size=smoke", "size=default") for s in common]
    with pytest.raises(RuntimeError, match="no completed experiment run of size 'default'.*runs of size smoke"):
        tables_from_runs(compose_cfg("evaluate", ["mode=tables", "name=my_interrogator_lab", *other]))
    with pytest.raises(ValueError, match="no completed experiment 'nope'.*my_interrogator_lab"):
        tables_from_runs(compose_cfg("evaluate", ["mode=tables", "name=nope", *common]))
