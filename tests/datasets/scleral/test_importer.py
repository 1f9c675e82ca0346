"""The scleral text importer: layouts, column mapping, time formats, clear errors, nothing half-written."""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from datasets.scleral.fbg import FBGCalibration, force_from_shifts
from datasets.scleral.importer import TextImportConfig, import_text_recordings
from datasets.scleral.simulator import USERS, run_trial
from datasets.store import DataValidationError, open_store

FBG_COLS = [f"ch{f}_s{s}" for s in (1, 2, 3) for f in (1, 2, 3)]  # segment-major: I, II, III


@pytest.fixture(scope="module")
def trial():
    rec = run_trial(USERS["U1"], 11)
    return {k: v[:800] for k, v in rec.items()}


def interrogator_frame(trial, absolute=True):
    lam0 = 1530.0 + 4.0 * np.arange(9)
    shifts = np.concatenate([trial["fbg"].reshape(-1, 6), np.zeros((len(trial["time"]), 3))], axis=1).astype(float)
    values = lam0 + shifts / 1000.0 if absolute else shifts
    df = pd.DataFrame(values, columns=FBG_COLS)
    df.insert(0, "t_ms", trial["time"] * 1000.0)
    return df


def cfg(**kw):
    base = dict(
        columns={"time": "t_ms", "fbg": FBG_COLS},
        time_format="ms",
        wavelength_unit="nm",
        reference_samples=50,
        filename_pattern=r"(?P<user>U\d)_(?P<trial>\d+)",
        calibration="paper",  # issue 22.8: wavelengths need a declared calibration
    )
    base.update(kw)
    return TextImportConfig(**base)


def test_absolute_wavelengths_in_nm(tmp_path, trial):
    interrogator_frame(trial).to_csv(tmp_path / "U1_007.csv", index=False)
    out = import_text_recordings(str(tmp_path / "*.csv"), tmp_path / "s.h5", cfg())
    store = open_store(out)
    row = store.manifest.iloc[0]
    assert (row["recording_id"], row["user"], row["trial"]) == ("U1-T007", "U1", 7)
    assert row["sample_rate_hz"] == pytest.approx(200.0)
    shifts = trial["fbg"].astype(float)
    expected = force_from_shifts(shifts - shifts[:50].mean(axis=0), FBGCalibration())
    np.testing.assert_allclose(store.read("U1-T007", "force"), expected, atol=0.05)
    np.testing.assert_allclose(store.read("U1-T007", "time"), trial["time"] - trial["time"][0], atol=1e-9)


def test_headerless_semicolon_shifts_by_index(tmp_path, trial):
    df = interrogator_frame(trial, absolute=False)
    df.to_csv(tmp_path / "U2_003.txt", index=False, header=False, sep=";")
    c = cfg(columns={"time": 0, "fbg": list(range(1, 10))}, header=False, delimiter=";", wavelength_unit="pm", absolute_wavelengths=False)
    store = open_store(import_text_recordings(str(tmp_path / "*.txt"), tmp_path / "s.h5", c))
    np.testing.assert_allclose(store.read("U2-T003", "force"), trial["force"], atol=0.05)


def test_force_columns_and_clock_time(tmp_path, trial):
    stamps = pd.Timestamp("2026-01-01 10:00:00") + pd.to_timedelta(trial["time"], unit="s")
    df = pd.DataFrame({"clock": stamps.strftime("%H:%M:%S.%f"), "Fx_N": trial["force"][:, 0] / 1000, "Fy_N": trial["force"][:, 1] / 1000})
    df.to_csv(tmp_path / "U4_001.csv", index=False)
    c = cfg(columns={"time": "clock", "force": ["Fx_N", "Fy_N"]}, time_format="%H:%M:%S.%f", force_unit_scale=1000.0)
    store = open_store(import_text_recordings([tmp_path / "U4_001.csv"], tmp_path / "s.h5", c))
    np.testing.assert_allclose(store.read("U4-T001", "force"), trial["force"], atol=1e-3)
    assert not store.has_channel("U4-T001", "fbg")


def _text_cell(df):
    df["ch2_s1"] = df["ch2_s1"].astype(object)
    df.loc[17, "ch2_s1"] = "n/a"
    return df


def _drop_column(df):
    return df.drop(columns=["ch3_s2"])


def _time_backwards(df):
    df.loc[40, "t_ms"] = 0.0
    return df


@pytest.mark.parametrize(
    "mutate, field, words",
    [
        (_text_cell, "ch2_s1", "line 19: value 'n/a' is not a finite number"),
        (_drop_column, "ch3_s2", "not found"),
        (_time_backwards, "t_ms", "line 42: timestamps not strictly increasing"),
    ],
)
def test_bad_files_name_file_line_and_column(tmp_path, trial, mutate, field, words):
    interrogator_frame(trial).to_csv(tmp_path / "U1_001.csv", index=False)
    bad = tmp_path / "U1_002.csv"
    mutate(interrogator_frame(trial)).to_csv(bad, index=False)
    target = tmp_path / "s.h5"
    with pytest.raises(DataValidationError) as err:
        import_text_recordings(str(tmp_path / "*.csv"), target, cfg())
    assert err.value.file == str(bad) and err.value.field == field and err.value.recording == "U1-T002"
    assert words in str(err.value)
    assert not target.exists() and not any(p.name.startswith(".s.h5") for p in tmp_path.iterdir())


def test_no_files_and_bad_names(tmp_path, trial):
    with pytest.raises(DataValidationError, match="no files match"):
        import_text_recordings(str(tmp_path / "*.csv"), tmp_path / "s.h5", cfg())
    interrogator_frame(trial).to_csv(tmp_path / "session.csv", index=False)
    with pytest.raises(DataValidationError, match="filename_pattern"):
        import_text_recordings(str(tmp_path / "*.csv"), tmp_path / "s.h5", cfg())
    assert not Path(tmp_path / "s.h5").exists()
