"""Table III (the ablation) on a store without IMU (issue 11): the variants that need no IMU run,
those that need it are recorded as skipped in the tables (row marked, reason with the override)."""

from __future__ import annotations

import numpy as np
import pytest

from tests.conftest import compose_cfg, tmp_overrides
from tests.datasets.palpation.test_palpation_kinematics import kinematics_store

NEED_IMU = ("all", "no_modulus", "no_video", "Ridge-IMU")
RUN = ("no_imu", "video_only", "Mean", "Ridge-Grey8")


@pytest.mark.slow
def test_table3_on_a_store_without_imu_runs_the_other_variants(tmp_path):
    from pipelines.fold_loop import run_experiment

    store = kinematics_store(tmp_path / "noimu.h5", duration_s=2.0)
    cfg = compose_cfg("train", ["experiment=palpation_table3", "size=smoke", f"dataset.store={store}", "dataset.simulate_if_missing=false",
                                "protocol.base.n_splits=2", "model.backbone=resnet18", "model.weights=none", "model.input_size=32", "trainer.max_epochs=1",
                                "trainer.enable_progress_bar=false", *tmp_overrides(tmp_path)])
    agg = run_experiment(cfg)
    for v in RUN:
        assert np.isfinite(agg[f"{v}/rmse_fz.mean"]), v
    for v in NEED_IMU:
        assert not any(k.startswith(f"{v}/") for k in agg), v
    report = tmp_path / "reports" / "palpation" / "palpation_table3"
    for v in NEED_IMU:
        for f in ("fold0", "fold1"):
            assert "model.inputs.imu=false" in (report / v / f / "skipped.txt").read_text()
    summary = (report / "table3_ablation_summary.md").read_text()
    table3 = (report / "table3_ablation.md").read_text()
    rows = {line.split("|")[1].strip(): line for line in summary.splitlines() if line.startswith("| ") and "---" not in line}
    for v in NEED_IMU:   # a row marked skipped, without numbers
        row = next(r for name, r in rows.items() if name.split(" (")[0] == v)
        assert "(skipped)" in row and row.split("|")[2].strip() == "-", v
    assert "Skipped (an input the variant needs is absent from the store)" in table3 and "model.inputs.imu=false" in table3
    for v in RUN:        # a row with numbers
        row = next(r for name, r in rows.items() if name.split(" (")[0] == v)
        assert "(skipped)" not in row and "±" in row.split("|")[2], v
