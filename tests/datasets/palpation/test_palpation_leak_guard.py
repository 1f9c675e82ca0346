"""Issue 22, items 9 and 10: no force target among a palpation recording's inputs (force and
kinematics or IMU in one file: the default kinematics channels leave the force columns out, a listed
target is refused by name), and the input subset of docs/importing.md (``model.inputs.kinematics=true ...``)
composes as written (through train.py's argv rewrite). Every file is written here."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from core.errors import DataValidationError
from datasets.palpation.importer import PalpationImportConfig, import_palpation
from datasets.store.reader import open_store

IMU = [f"{s}_{c}" for s in ("left", "right") for c in ("ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz")]


def one_file_recording(root: Path, imu: bool = False) -> Path:
    """A robot log holding force and kinematics (and IMU) in one file, listed twice in the index."""
    n = 50
    t = np.arange(n) / 50.0
    data = {"time": t, "x": np.sin(t), "y": np.cos(t), "vz": t * 0.1, "fx": 0.1 * t, "fy": -0.1 * t, "fz": 1.0 + t}
    if imu:
        data.update({c: np.full(n, 0.5) for c in IMU})
    pd.DataFrame(data).to_csv(root / "log.csv", index=False)
    row = {"recording_id": "r1", "operator": "O1", "tissue": "T120", "task": "left", "youngs_modulus_kpa": "120",
           "video": "", "frame_times": "", "imu": "log.csv" if imu else "", "kinematics": "log.csv", "force": "log.csv"}
    pd.DataFrame([row]).to_csv(root / "index.csv", index=False)
    return root / "index.csv"


def test_the_default_kinematics_channels_leave_the_force_targets_out(tmp_path):
    index = one_file_recording(tmp_path)
    store = open_store(import_palpation(index, tmp_path / "s.h5", PalpationImportConfig(frame_size=None)))
    assert store.manifest.iloc[0]["kinematics_columns"] == "x y vz"       # "all but time" is all but time and the targets
    assert store.read("r1", "kinematics").shape == (50, 3)
    np.testing.assert_allclose(store.read("r1", "force")[:, 2], 1.0 + np.arange(50) / 50.0, rtol=1e-6)


@pytest.mark.parametrize("channels", [["x", "fz"], [1, 6]])
def test_a_listed_target_is_refused_by_name(tmp_path, channels):
    index = one_file_recording(tmp_path)
    cfg = PalpationImportConfig(frame_size=None, kinematics_columns={"time": "time", "channels": channels})
    with pytest.raises(DataValidationError) as err:
        import_palpation(index, tmp_path / "s.h5", cfg)
    assert err.value.field == "fz" and err.value.recording == "r1"
    assert "is a force target (the force columns read: ['fx', 'fy', 'fz'])" in str(err.value)
    assert "kinematics_columns.channels" in str(err.value) and not (tmp_path / "s.h5").exists()


def test_a_target_in_another_file_is_matched_without_case(tmp_path):
    index = one_file_recording(tmp_path)
    pd.DataFrame({"time": np.arange(50) / 50.0, "x": 0.0, "Fz": 1.0}).to_csv(tmp_path / "kin.csv", index=False)
    pd.read_csv(index).assign(kinematics="kin.csv").to_csv(index, index=False)
    store = open_store(import_palpation(index, tmp_path / "s.h5", PalpationImportConfig(frame_size=None)))
    assert store.manifest.iloc[0]["kinematics_columns"] == "x"
    with pytest.raises(DataValidationError, match=r"kinematics column 'Fz' is a force target"):
        import_palpation(index, tmp_path / "t.h5", PalpationImportConfig(frame_size=None, kinematics_columns={"channels": ["x", "Fz"]}))


def test_an_imu_column_that_is_a_target_is_refused(tmp_path):
    index = one_file_recording(tmp_path, imu=True)
    left = [*IMU[:8], "fy"]
    with pytest.raises(DataValidationError, match=r"field 'fy': imu left column 'fy' is a force target .* importer.settings.imu_columns.left"):
        import_palpation(index, tmp_path / "s.h5", PalpationImportConfig(frame_size=None, imu_columns={"left": left, "right": IMU[9:]}))
    store = open_store(import_palpation(index, tmp_path / "ok.h5", PalpationImportConfig(frame_size=None)))
    assert bool(store.manifest.iloc[0]["has_imu"]) and store.manifest.iloc[0]["kinematics_columns"].split()[:3] == ["x", "y", "vz"]


def test_the_documented_input_subset_composes_as_written():
    """docs/importing.md: ``python train.py dataset=palpation model=palpation/visual_inertial dataset.store=...
    model.inputs.kinematics=true model.inputs.video=false model.inputs.imu=false model.inputs.modulus=false``
    (the flags, ``model.inputs``' one form): the command's overrides, read from the page, give the kinematics alone."""
    import re
    import shlex

    from hydra.utils import instantiate

    from tests.conftest import ROOT, compose_cfg

    page = (ROOT / "docs" / "importing.md").read_text()
    command = re.search(r"`(python train.py dataset=palpation model=palpation/visual_inertial dataset.store=[^`]+)`", page).group(1)
    cfg = compose_cfg("train", shlex.split(command)[2:])
    assert instantiate(cfg.datamodule.inputs).used == ("kinematics",)
    assert cfg.dataset.store == "data/palpation_imported.h5"
