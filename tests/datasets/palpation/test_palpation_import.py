"""Palpation import of recordings as labs hand them over (issue 11): delimiter / comment / trailing
character, time units of every stream, a frame-index clock, the refusal of a headered file without
a time column, frame size and encoding from config, unique ids naming both sources, kinematics.
Every file is made here, small."""

from __future__ import annotations

from pathlib import Path

import cv2
import h5py
import numpy as np
import pandas as pd
import pytest

from core.errors import DataValidationError
from datasets.palpation.importer import PalpationImportConfig, import_palpation
from datasets.store.reader import open_store

IMU_COLS = [f"{s}_{c}" for s in ("left", "right") for c in ("ax", "ay", "az", "gx", "gy", "gz", "mx", "my", "mz")]


def frames_folder(root: Path, n: int, hw: tuple[int, int] = (48, 40), seed: int = 0) -> tuple[Path, np.ndarray]:
    """n RGB PNG frames of size hw in a folder (and a thumbnail to exclude); returns the folder and the RGB frames."""
    rng = np.random.default_rng(seed)
    folder = root / "frames"
    folder.mkdir(parents=True, exist_ok=True)
    frames = rng.integers(0, 256, size=(n, *hw, 3), dtype=np.uint8)
    for i, f in enumerate(frames):
        cv2.imwrite(str(folder / f"{i:04d}.png"), f[..., ::-1].copy())
    cv2.imwrite(str(folder / "zz_thumb.png"), frames[0, :8, :8, ::-1].copy())
    return folder, frames


def write_index(root: Path, rows: list[dict], name: str = "index.csv") -> Path:
    base = {"recording_id": "r1", "operator": "O1", "tissue": "T120", "task": "left", "youngs_modulus_kpa": "120",
            "video": "", "frame_times": "", "imu": "", "kinematics": "", "force": "force.txt"}
    pd.DataFrame([{**base, **r} for r in rows]).to_csv(root / name, index=False)
    return root / name


def test_lab_text_layout_time_units_and_frame_index_clock(tmp_path):
    """Whitespace-delimited files with comments, CRLF and a trailing backslash; force in ms, IMU in us;
    frames timed by a frame-index column of a frame_times file; every stream 2 s long."""
    n_f, n_i = 200, 100                                        # 100 Hz force, 50 Hz IMU over 2 s
    fz = np.sin(np.linspace(0, 3, n_f))
    lines = ["# force log, ms", "", "t_ms  Fz \\"] + [f"{10.0 * i:.1f}\t{v:.6f} \\" for i, v in enumerate(fz)]
    (tmp_path / "force.txt").write_bytes(("\r\n".join(lines) + "\r\n").encode())
    imu = np.arange(n_i * 18, dtype=float).reshape(n_i, 18) / 100.0
    rows = ["time " + " ".join(IMU_COLS)] + [f"{int(i * 20000)} " + " ".join(f"{v:.2f}" for v in r) for i, r in enumerate(imu)]
    (tmp_path / "imu.txt").write_text("# imu, us\n" + "\n".join(r + " \\" for r in rows) + "\n")
    folder, frames = frames_folder(tmp_path, 20)
    # 20 frames at frame indices 0, 3, 6, ... of a 30 Hz camera: 10 Hz, 2 s
    (tmp_path / "ftimes.txt").write_text("frame\n" + "\n".join(str(3 * i) for i in range(20)) + "\n")
    index = write_index(tmp_path, [{"force": "force.txt", "imu": "imu.txt", "video": "frames", "frame_times": "ftimes.txt"}])
    cfg = PalpationImportConfig(frame_size=None, text={"delimiter": "whitespace", "strip_trailing": "\\"},
                                time_units={"force": "ms", "imu": "us", "frames": "frame"}, frame_time_column="frame",
                                force_columns={"time": "t_ms", "fx": None, "fy": None, "fz": "Fz"}, frame_exclude=["*_thumb.png"])
    s = open_store(import_palpation(index, tmp_path / "s.h5", cfg))
    t = s.read("r1", "time")
    assert t[-1] == pytest.approx(1.99) and np.diff(t) == pytest.approx(np.full(n_f - 1, 0.01))   # ms -> s, not "1990 s"
    assert s.read("r1", "force")[:, 2] == pytest.approx(fz, abs=1e-6)
    assert s.read("r1", "imu_time")[-1] == pytest.approx(1.98)                                    # us -> s
    assert s.read("r1", "imu_left")[3] == pytest.approx(imu[3, :9]) and s.read("r1", "imu_right")[3] == pytest.approx(imu[3, 9:])
    ft = s.read("r1", "frame_time")
    assert ft == pytest.approx(np.arange(20) * 0.1)                                               # frame index / 30 Hz
    got = s.read("r1", "frames")
    assert got.shape == (20, 48, 40, 3) and np.array_equal(got, frames)                           # native size, thumb excluded
    man = s.manifest.set_index("recording_id")
    assert man.loc["r1", "frame_size"] == "48x40" and bool(man.loc["r1", "has_imu"]) and man.loc["r1", "force_axes"] == 1


def test_force_rate_is_never_applied_silently_to_a_headered_file(tmp_path):
    (tmp_path / "force.txt").write_text("fz\n" + "\n".join(f"{v:.3f}" for v in np.linspace(0, 1, 50)) + "\n")
    index = write_index(tmp_path, [{}])
    with pytest.raises(DataValidationError, match=r"no time column 'time'.*force_columns\.time=null") as err:
        import_palpation(index, tmp_path / "s.h5", PalpationImportConfig())
    assert err.value.recording == "r1" and not (tmp_path / "s.h5").exists()
    # the deliberate choice: time mapped to null -> rows at force_rate_hz
    cfg = PalpationImportConfig(force_rate_hz=25.0, force_columns={"time": None, "fx": "fx", "fy": "fy", "fz": "fz"})
    s = open_store(import_palpation(index, tmp_path / "s.h5", cfg))
    assert s.read("r1", "time")[-1] == pytest.approx(49 / 25.0)
    # an IMU file with a header and no time column is refused too (no silent imu_rate_hz)
    pd.DataFrame(np.zeros((50, 18)), columns=IMU_COLS).to_csv(tmp_path / "imu.csv", index=False)
    write_index(tmp_path, [{"imu": "imu.csv"}], "with_imu.csv")
    with pytest.raises(DataValidationError, match=r"imu_columns\.time"):
        import_palpation(tmp_path / "with_imu.csv", tmp_path / "i.h5", cfg)
    # a headerless file is timed at force_rate_hz, as documented; a headerless two-column file is refused
    (tmp_path / "bare.txt").write_text("\n".join(f"{v:.3f}" for v in np.linspace(0, 1, 40)) + "\n")
    write_index(tmp_path, [{"force": "bare.txt"}], "bare.csv")
    assert open_store(import_palpation(tmp_path / "bare.csv", tmp_path / "b.h5", PalpationImportConfig(force_rate_hz=20.0))
                      ).read("r1", "time")[-1] == pytest.approx(39 / 20.0)
    (tmp_path / "two.txt").write_text("0.0,1.0\n0.1,2.0\n")
    write_index(tmp_path, [{"force": "two.txt"}], "two.csv")
    with pytest.raises(DataValidationError, match="headerless force file must hold one column"):
        import_palpation(tmp_path / "two.csv", tmp_path / "t.h5", PalpationImportConfig())


def test_frame_size_from_config_and_frame_encoding(tmp_path):
    folder, frames = frames_folder(tmp_path, 10)
    pd.DataFrame({"time": np.arange(100) / 300.0, "fz": np.linspace(0, 1, 100)}).to_csv(tmp_path / "force.txt", index=False)
    index = write_index(tmp_path, [{"video": "frames"}])
    default = PalpationImportConfig(frame_exclude=["*_thumb.png"])
    assert default.frame_hw is None and default.max_frame_side == 128   # the default: the recorded size up to a cap
    s = open_store(import_palpation(index, tmp_path / "d.h5", default))
    assert np.array_equal(s.read("r1", "frames"), frames)      # 48 x 40: within the cap, not shrunk
    s = open_store(import_palpation(index, tmp_path / "r.h5", PalpationImportConfig(frame_size=[24, 20], frame_exclude=["*_thumb.png"])))
    expect = cv2.resize(frames[4], (20, 24), interpolation=cv2.INTER_AREA)
    assert np.array_equal(s.read("r1", "frames")[4], expect)   # [H, W], resized by area
    with h5py.File(tmp_path / "r.h5") as h5:
        assert h5.attrs["frame_encoding"] == "raw"             # raw by default
    s = open_store(import_palpation(index, tmp_path / "p.h5", PalpationImportConfig(frame_size=None, frame_encoding="png",
                                                                                  frame_exclude=["*_thumb.png"])))
    with h5py.File(tmp_path / "p.h5") as h5:
        assert h5.attrs["frame_encoding"] == "png" and h5["recordings/r1/frames"].attrs["encoding"] == "png"
    assert np.array_equal(s.read("r1", "frames"), frames)      # PNG is lossless
    # without the exclude the 8 x 8 thumbnail makes frames of two sizes at the recorded size: refused, naming the setting
    with pytest.raises(DataValidationError, match="frame_size"):
        import_palpation(index, tmp_path / "x.h5", PalpationImportConfig(frame_size=None))
    with pytest.raises(ValueError, match="frame_size"):
        PalpationImportConfig(frame_size=[1, 2, 3])


def test_large_frames_are_capped_at_max_frame_side_and_the_import_says_so(tmp_path, caplog):
    """Frames of 300 x 200 px with no frame_size: stored at 128 x 85 (the longer side at the cap, the
    aspect kept, resized by area), both sizes logged; max_frame_side null keeps 300 x 200; a set
    frame_size wins over the cap."""
    folder, frames = frames_folder(tmp_path, 4, hw=(300, 200))
    pd.DataFrame({"time": np.arange(40) / 300.0, "fz": np.linspace(0, 1, 40)}).to_csv(tmp_path / "force.txt", index=False)
    index = write_index(tmp_path, [{"video": "frames"}])
    with caplog.at_level("INFO", logger="datasets.palpation.importer"):
        s = open_store(import_palpation(index, tmp_path / "c.h5", PalpationImportConfig(frame_exclude=["*_thumb.png"])))
    got = s.read("r1", "frames")
    assert got.shape == (4, 128, 85, 3)
    assert np.array_equal(got[2], cv2.resize(frames[2], (85, 128), interpolation=cv2.INTER_AREA))
    assert "300 x 200 px stored at 128 x 85" in caplog.text and "max_frame_side=128" in caplog.text
    s = open_store(import_palpation(index, tmp_path / "n.h5", PalpationImportConfig(max_frame_side=None, frame_exclude=["*_thumb.png"])))
    assert np.array_equal(s.read("r1", "frames"), frames)
    s = open_store(import_palpation(index, tmp_path / "f.h5", PalpationImportConfig(frame_size=[30, 20], frame_exclude=["*_thumb.png"])))
    assert s.read("r1", "frames").shape == (4, 30, 20, 3)
    with pytest.raises(ValueError, match="max_frame_side"):
        PalpationImportConfig(max_frame_side=0)


def test_duplicate_ids_name_both_sources_and_filename_fields(tmp_path):
    for name in ("O1_T120_a.csv", "O2_T90_b.csv"):
        pd.DataFrame({"time": np.arange(20) / 10.0, "fz": np.ones(20)}).to_csv(tmp_path / name, index=False)
    write_index(tmp_path, [{"force": "O1_T120_a.csv"}, {"force": "O2_T90_b.csv"}], "dup.csv")
    with pytest.raises(DataValidationError, match=r"O2_T90_b\.csv.*O1_T120_a\.csv|O1_T120_a\.csv.*O2_T90_b\.csv"):
        import_palpation(tmp_path / "dup.csv", tmp_path / "d.h5", PalpationImportConfig())
    write_index(tmp_path, [{"recording_id": "a", "operator": "", "tissue": "", "force": "O1_T120_a.csv"},
                           {"recording_id": "b", "operator": "", "tissue": "", "force": "O2_T90_b.csv"}], "named.csv")
    cfg = PalpationImportConfig(filename_pattern=r"(?P<operator>O\d+)_(?P<tissue>T\d+)_(?P<take>\w+)")
    man = open_store(import_palpation(tmp_path / "named.csv", tmp_path / "n.h5", cfg)).manifest.set_index("recording_id")
    assert list(man["operator"]) == ["O1", "O2"] and list(man["tissue"]) == ["T120", "T90"] and list(man["take"]) == ["a", "b"]


def test_kinematics_stream_any_named_columns(tmp_path):
    n = 60
    pd.DataFrame({"time": np.arange(n) / 30.0, "fz": np.linspace(0, 2, n)}).to_csv(tmp_path / "force.txt", index=False)
    kin = pd.DataFrame({"t": np.arange(n // 2) * 1000.0 / 15.0, "x": np.arange(n // 2) * 1.0, "qw": np.ones(n // 2), "vz": -np.ones(n // 2)})
    kin.to_csv(tmp_path / "kin.csv", index=False)
    index = write_index(tmp_path, [{"kinematics": "kin.csv"}])
    cfg = PalpationImportConfig(kinematics_columns={"time": "t", "channels": None}, time_units={"kinematics": "ms"})
    s = open_store(import_palpation(index, tmp_path / "k.h5", cfg))
    man = s.manifest.set_index("recording_id")
    assert man.loc["r1", "kinematics_columns"] == "x qw vz" and bool(man.loc["r1", "has_kinematics"]) and not man.loc["r1", "has_imu"]
    assert s.read("r1", "kinematics").shape == (n // 2, 3) and s.read("r1", "kin_time")[-1] == pytest.approx(29 / 15.0)
    assert s.read("r1", "kinematics")[5] == pytest.approx([5.0, 1.0, -1.0])
    cfg = PalpationImportConfig(kinematics_columns={"time": "t", "channels": ["vz", "x"]}, time_units={"kinematics": "ms"})
    s = open_store(import_palpation(index, tmp_path / "k2.h5", cfg))
    assert s.read("r1", "kinematics")[5] == pytest.approx([-1.0, 5.0])
    with pytest.raises(DataValidationError, match="column 'nope'"):
        import_palpation(index, tmp_path / "k3.h5", PalpationImportConfig(kinematics_columns={"time": "t", "channels": ["nope"]},
                                                                          time_units={"kinematics": "ms"}))


def test_import_from_config_globs_of_index_files_with_excludes(tmp_path):
    from omegaconf import OmegaConf

    from datasets.palpation.importer import import_from_config

    for lab in ("a", "b", "old"):
        d = tmp_path / lab
        d.mkdir()
        pd.DataFrame({"time": np.arange(30) / 10.0, "fz": np.linspace(0, 1, 30)}).to_csv(d / "force.txt", index=False)
        write_index(d, [{"recording_id": f"{lab}1"}])
    cfg = OmegaConf.create({"importer": {"files": [str(tmp_path / "*" / "index.csv")], "exclude": [str(tmp_path / "old" / "*")],
                                         "out": str(tmp_path / "s.h5"),
                                         "settings": {"frame_size": 32, "text": {"delimiter": ",", "comment": "#", "strip_trailing": ""}}}})
    s = open_store(import_from_config(cfg))
    assert sorted(s.manifest["recording_id"]) == ["a1", "b1"]
    cfg.importer.files = str(tmp_path / "a" / "index.csv")   # one plain path, as before
    assert list(open_store(import_from_config(cfg)).manifest["recording_id"]) == ["a1"]


def test_unknown_setting_and_time_unit_are_refused():
    with pytest.raises(ValueError, match=r"unknown key\(s\) \['force_time_unit'\].*time_units"):
        PalpationImportConfig.from_config({"force_time_unit": "ms"})
    with pytest.raises(ValueError, match="time_units"):
        PalpationImportConfig(time_units={"force": "minutes"})


def test_frame_encoding_video_ref_decodes_the_video_on_demand(tmp_path):
    """importer.settings.frame_encoding=video_ref: the store keeps the video's path and frame indices;
    frames read back equal those of a raw import of the same video (same decode, same fit)."""
    from tests.datasets.store.test_frame_encoding import scene, write_avi

    write_avi(tmp_path / "clip.avi", scene(n=30, h=48, w=64), fps=30.0)
    pd.DataFrame({"time": np.arange(100) / 100.0, "fz": np.linspace(0, 1, 100)}).to_csv(tmp_path / "force.txt", index=False)
    index = write_index(tmp_path, [{"video": "clip.avi"}])
    raw = open_store(import_palpation(index, tmp_path / "raw.h5", PalpationImportConfig(frame_size=[24, 32])))
    ref = open_store(import_palpation(index, tmp_path / "ref.h5", PalpationImportConfig(frame_size=[24, 32], frame_encoding="video_ref")))
    assert ref.frame_encoding == "video_ref" and ref.shape("r1", "frames") == raw.shape("r1", "frames") == (30, 24, 32, 3)
    np.testing.assert_array_equal(ref.read("r1", "frames"), raw.read("r1", "frames"))
    np.testing.assert_array_equal(ref.read("r1", "frames", 17), raw.read("r1", "frames", 17))
    np.testing.assert_array_equal(ref.read("r1", "frame_time"), raw.read("r1", "frame_time"))
    assert (tmp_path / "ref.h5").stat().st_size < (tmp_path / "raw.h5").stat().st_size / 4
    from datasets.palpation.importer import reference_frames

    placeholder = reference_frames(tmp_path / "clip.avi", (24, 32), "r1")   # the import keeps no decoded frames
    assert placeholder.shape == (30, 24, 32, 3) and placeholder.strides[0] == 0 and placeholder.base.nbytes <= 24 * 32 * 3
    # a folder of images has no video to refer to: refused, naming the setting
    frames_folder(tmp_path, 30)
    folder_index = write_index(tmp_path, [{"video": "frames"}], "folder.csv")
    with pytest.raises(DataValidationError, match="frame_encoding=raw, png or jpeg"):
        import_palpation(folder_index, tmp_path / "f.h5", PalpationImportConfig(frame_encoding="video_ref", frame_exclude=["*_thumb.png"]))


def two_kinematics_recordings(tmp_path, columns_b: list[str]) -> Path:
    """Recordings r1 (kinematics columns x, y, vz) and r2 (``columns_b``, values by name: x = 1, y = 2, vz = 3)."""
    n = 40
    pd.DataFrame({"time": np.arange(n) / 20.0, "fz": np.linspace(0, 1, n)}).to_csv(tmp_path / "force.txt", index=False)
    value = {"x": 1.0, "y": 2.0, "vz": 3.0, "qw": 4.0}
    for name, cols in (("kin1.csv", ["x", "y", "vz"]), ("kin2.csv", columns_b)):
        pd.DataFrame({"time": np.arange(n) / 20.0, **{c: np.full(n, value[c]) for c in cols}}).to_csv(tmp_path / name, index=False)
    return write_index(tmp_path, [{"recording_id": "r1", "kinematics": "kin1.csv"}, {"recording_id": "r2", "kinematics": "kin2.csv"}])


def test_kinematics_columns_are_matched_by_name_across_recordings(tmp_path):
    """The same columns in another order are reordered to the first recording's; other columns are
    refused naming both files and the columns; a store made otherwise is refused by the datamodule."""
    index = two_kinematics_recordings(tmp_path, ["vz", "x", "y"])
    s = open_store(import_palpation(index, tmp_path / "s.h5", PalpationImportConfig()))
    assert s.read("r2", "kinematics")[0] == pytest.approx([1.0, 2.0, 3.0])          # x, y, vz as in r1
    assert set(s.manifest["kinematics_columns"]) == {"x y vz"}
    index = two_kinematics_recordings(tmp_path, ["x", "qw", "vz"])
    with pytest.raises(DataValidationError, match=r"kin2\.csv.*differ from those of .*kin1\.csv.*only here: \['qw'\]; only there: \['y'\]"):
        import_palpation(index, tmp_path / "t.h5", PalpationImportConfig())
    assert not (tmp_path / "t.h5").exists()

    from datasets.palpation.datamodule import check_kinematics_columns
    from datasets.palpation.schema import PALPATION_SCHEMA
    from datasets.store.writer import StoreWriter

    with StoreWriter(tmp_path / "w.h5", PALPATION_SCHEMA) as w:                      # written elsewhere, order not matched
        for rid, cols in (("a", "x y vz"), ("b", "vz x y")):
            w.add(rid, {"time": np.arange(10) / 10.0, "force": np.zeros((10, 3), np.float32), "kin_time": np.arange(10) / 10.0,
                        "kinematics": np.zeros((10, 3), np.float32)},
                  {"operator": "O1", "tissue": "T1", "task": "left", "youngs_modulus_kpa": 1.0, "kinematics_columns": cols,
                   "has_kinematics": True, "has_video": False, "has_imu": False, "force_axes": 3, "source": "test"})
    with pytest.raises(DataValidationError, match=r"recording 'b'.*\['vz', 'x', 'y'\] differ from those of recording 'a'.*another order"):
        check_kinematics_columns(open_store(tmp_path / "w.h5"), ["a", "b"])


def test_default_ids_of_index_files_of_one_name_in_two_folders_are_unique(tmp_path):
    for lab in ("lab1", "lab2"):
        d = tmp_path / lab
        d.mkdir()
        pd.DataFrame({"time": np.arange(30) / 10.0, "fz": np.linspace(0, 1, 30)}).to_csv(d / "force.txt", index=False)
        write_index(d, [{"recording_id": ""}, {"recording_id": ""}])
    s = open_store(import_palpation([tmp_path / "lab1" / "index.csv", tmp_path / "lab2" / "index.csv"], tmp_path / "s.h5",
                                    PalpationImportConfig()))
    assert list(s.manifest["recording_id"]) == ["lab1-index-line2", "lab1-index-line3", "lab2-index-line2", "lab2-index-line3"]
    one = open_store(import_palpation(tmp_path / "lab1" / "index.csv", tmp_path / "one.h5", PalpationImportConfig()))
    assert list(one.manifest["recording_id"]) == ["index-line2", "index-line3"]                 # a lone index: as before


def test_resampling_says_how_many_samples_of_each_stream_it_uses(tmp_path, caplog):
    """Force 2.0 s at 100 Hz, 23 frames at 10 Hz (2.3 s, within the 0.5 s tolerance): the common
    duration is the force's 2.0 s, so 20 of the 23 frames and all 200 force samples are used; the
    report says so, once."""
    from datasets.palpation.sequences import SequenceSpec, load_sequence, report_resampling

    frames_folder(tmp_path, 23)
    pd.DataFrame({"time": np.arange(200) / 100.0, "fz": np.linspace(0, 1, 200)}).to_csv(tmp_path / "force.txt", index=False)
    (tmp_path / "ft.txt").write_text("t\n" + "\n".join(f"{i / 10:.1f}" for i in range(23)) + "\n")
    index = write_index(tmp_path, [{"video": "frames", "frame_times": "ft.txt"}])
    store = open_store(import_palpation(index, tmp_path / "s.h5", PalpationImportConfig(frame_exclude=["*_thumb.png"])))
    seq = load_sequence(store, "r1", SequenceSpec(rate_hz=5.0))
    assert seq.samples == {"force": (200, 200), "frames": (20, 23)} and len(seq.targets) == 10
    with caplog.at_level("INFO", logger="datasets.palpation.sequences"):
        text = report_resampling([seq], 5.0, str(store.path))
        report_resampling([seq], 5.0, str(store.path))
    assert "frames 20 of 23 (1 recording cut)" in text and "force 200 of 200" in text
    assert caplog.text.count("resampling 1 recordings") == 1


def _recording_folder(root: Path, name: str, seconds: float = 2.0, meta: dict | None = None, video: str = "frames") -> Path:
    """One folder of the folder layout: force.csv (100 Hz), imu.csv (50 Hz), frames/ (10 Hz), meta.json."""
    import json

    d = root / name
    d.mkdir(parents=True)
    n = int(round(seconds * 100))
    pd.DataFrame({"time": np.arange(n) / 100.0, "fz": np.sin(np.arange(n) / 10.0)}).to_csv(d / "force.csv", index=False)
    m = int(round(seconds * 50))
    pd.DataFrame(np.column_stack([np.arange(m) / 50.0, np.ones((m, 18))]), columns=["time", *IMU_COLS]).to_csv(d / "imu.csv", index=False)
    if video == "frames":
        frames_folder(d, int(round(seconds * 10)), hw=(24, 20))
        (d / "frames" / "zz_thumb.png").unlink()
        (d / "frame_times.txt").write_text("t\n" + "\n".join(f"{i / 10:.1f}" for i in range(int(round(seconds * 10)))) + "\n")
    if meta is not None:
        (d / "meta.json").write_text(json.dumps(meta))
    return d


def test_a_folder_of_recording_folders_imports_without_an_index(tmp_path):
    """importer.files = a folder: each sub-folder with a force file is a recording named after it, its
    streams found by file name, its labels from meta.json or filename_pattern on the folder name; the
    store equals the one imported from the equivalent index CSV."""
    root = tmp_path / "lab"
    _recording_folder(root, "O1_porcine_squeeze_1", meta={"operator": "O1", "tissue": "porcine", "task": "squeeze",
                                                          "youngs_modulus_kpa": 35, "session": "am"})
    _recording_folder(root, "O2_silicone_squeeze_1")
    (root / "notes").mkdir()                                   # no force file: not a recording
    cfg = PalpationImportConfig(filename_pattern=r"(?P<operator>O\d)_(?P<tissue>[a-z]+)_(?P<task>[a-z]+)_\d")
    s = open_store(import_palpation(root, tmp_path / "f.h5", cfg))
    man = s.manifest.set_index("recording_id")
    assert list(man.index) == ["O1_porcine_squeeze_1", "O2_silicone_squeeze_1"]
    assert man.loc["O1_porcine_squeeze_1", "youngs_modulus_kpa"] == 35.0 and man.loc["O1_porcine_squeeze_1", "session"] == "am"
    assert man.loc["O2_silicone_squeeze_1", "tissue"] == "silicone" and bool(man.loc["O2_silicone_squeeze_1", "has_imu"])
    rows = [{"recording_id": r, "operator": r[:2], "tissue": r.split("_")[1], "task": "squeeze", "youngs_modulus_kpa": ym,
             "video": f"{r}/frames", "frame_times": f"{r}/frame_times.txt", "imu": f"{r}/imu.csv", "force": f"{r}/force.csv"}
            for r, ym in (("O1_porcine_squeeze_1", "35"), ("O2_silicone_squeeze_1", ""))]
    via_index = open_store(import_palpation(write_index(root, rows), tmp_path / "i.h5", PalpationImportConfig()))
    for rid in man.index:
        for ch in ("time", "force", "imu_time", "imu_left", "frame_time", "frames"):
            assert np.array_equal(s.read(rid, ch), via_index.read(rid, ch)), (rid, ch)
    # labels from nowhere: refused naming the folder and the missing field
    bare = tmp_path / "bare"
    _recording_folder(bare, "rec1")
    with pytest.raises(DataValidationError, match="no 'operator'") as err:
        import_palpation(bare, tmp_path / "b.h5", PalpationImportConfig())
    assert err.value.recording == "rec1" and "rec1" in str(err.value) and not (tmp_path / "b.h5").exists()
    # a folder with no recording folder, and an index without its columns: the expected columns, with an example
    (tmp_path / "empty" / "x").mkdir(parents=True)
    with pytest.raises(DataValidationError, match=r"(?s)no recording folder.*recording_id,operator,tissue,task"):
        import_palpation(tmp_path / "empty", tmp_path / "e.h5", PalpationImportConfig())
    pd.DataFrame({"file": ["a.csv"]}).to_csv(tmp_path / "odd.csv", index=False)
    with pytest.raises(DataValidationError, match=r"(?s)no column 'recording_id'.*\nrecording_id,operator,tissue,task,youngs_modulus_kpa,video"):
        import_palpation(tmp_path / "odd.csv", tmp_path / "o.h5", PalpationImportConfig())


def test_a_label_with_a_dot_is_refused_by_name(tmp_path):
    root = tmp_path / "lab"
    _recording_folder(root, "r1", meta={"operator": "O1", "tissue": "silicone.10", "task": "squeeze"})
    with pytest.raises(DataValidationError, match=r"tissue 'silicone.10' holds a '\.'") as err:
        import_palpation(root, tmp_path / "s.h5", PalpationImportConfig())
    assert err.value.field == "tissue"


def test_segment_s_cuts_contiguous_segments_that_folds_keep_together(tmp_path):
    """A 7-s recording with segment_s 3: segments 0-3 s and 3-6 s (the last 1 s, under half a segment,
    left out), each stream's samples of its window with the clock from the window's start; a fold that
    splits one recording's segments between test and training is refused, grouping by
    source_recording builds it."""
    from pipelines.protocols import build_folds

    root = tmp_path / "lab"
    for r in ("a", "b", "c"):
        _recording_folder(root, r, seconds=7.0, meta={"operator": "O1", "tissue": "silicone", "task": "squeeze"})
    whole = open_store(import_palpation(root, tmp_path / "w.h5", PalpationImportConfig()))
    s = open_store(import_palpation(root, tmp_path / "s.h5", PalpationImportConfig(segment_s=3.0)))
    man = s.manifest.set_index("recording_id")
    assert list(man.index) == [f"{r}-seg{k:02d}" for r in "abc" for k in (0, 1)]
    assert list(man["source_recording"]) == ["a", "a", "b", "b", "c", "c"] and list(man["segment_start_s"]) == [0.0, 3.0] * 3
    assert man.loc["a-seg01", "duration_s"] == pytest.approx(3.0)
    f, t = whole.read("a", "force"), whole.read("a", "time")
    assert np.array_equal(s.read("a-seg01", "force"), f[(t >= 3.0 - 1e-9) & (t < 6.0 - 1e-9)])
    assert s.read("a-seg01", "time")[0] == pytest.approx(0.0) and len(s.read("a-seg01", "time")) == 300
    assert len(s.read("a-seg01", "frames")) == 30 and len(s.read("a-seg00", "imu_left")) == 150
    with pytest.raises(ValueError, match=r"segments of recording\(s\).*protocol.group_col=source_recording"):
        build_folds(s.manifest, {"name": "group_kfold", "n_splits": 3, "group_col": "recording_id", "val_fraction": 0.0}, 0)
    folds = build_folds(s.manifest, {"name": "group_kfold", "n_splits": 3, "group_col": "source_recording", "val_fraction": 0.0}, 0)
    assert len(folds) == 3 and all(len({r[0] for r in f.test}) == 1 for f in folds)
    with pytest.raises(ValueError, match="segment_s"):
        PalpationImportConfig(segment_s=3.0, frame_encoding="video_ref")
