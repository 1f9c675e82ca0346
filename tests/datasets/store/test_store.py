"""Recording store: round trip, atomic writes, frame access, and every bad-input case."""

from __future__ import annotations

import json
import pickle

import h5py
import numpy as np
import pytest
import torch

from datasets.store import ChannelSpec, DataValidationError, FamilySchema, StoreWriter, open_store, register_schema
from datasets.store.writer import manifest_csv_path

FRAMES = register_schema(
    FamilySchema(
        family="test_frames",
        channels=(
            ChannelSpec("time", (), unit="s", dtype="float64"),
            ChannelSpec("force", (3,), unit="N"),
            ChannelSpec("frame", (8, 6), kind="u", unit="px", frame=True, dtype="uint8"),
            ChannelSpec("imu", (18,), unit="mixed", required=False),
        ),
        manifest_columns=("operator", "tissue"),
    )
)


def recording(n=20, seed=0):
    rng = np.random.default_rng(seed)
    return {
        "time": np.arange(n) / 6.0,
        "force": rng.normal(size=(n, 3)).astype(np.float32),
        "frame": rng.integers(0, 255, size=(n, 8, 6), dtype=np.uint8),
    }


def write(path, recs):
    with StoreWriter(path, FRAMES) as w:
        for rid, arrays in recs.items():
            w.add(rid, arrays, {"operator": "A", "tissue": "T150"}, rates={"force": 6.0})
    return path


def test_round_trip_and_manifest(tmp_path):
    recs = {"r0": recording(20, 0), "r1": recording(12, 1)}
    path = write(tmp_path / "s.h5", recs)
    store = open_store(path)
    assert list(store.manifest["recording_id"]) == ["r0", "r1"]
    assert list(store.manifest["n_samples"]) == [20, 12]
    assert set(store.manifest.columns) >= {"operator", "tissue", "family"}
    np.testing.assert_array_equal(store.read("r1", "frame", 5), recs["r1"]["frame"][5])
    np.testing.assert_allclose(store.read("r0", "force", slice(3, 7)), recs["r0"]["force"][3:7])
    assert store.attrs("r0", "force") == {"unit": "N", "rate_hz": 6.0}
    assert store.h5["recordings/r0/frame"].chunks == (1, 8, 6)
    import pandas as pd

    csv = pd.read_csv(manifest_csv_path(path))
    assert list(csv["recording_id"]) == ["r0", "r1"]


def test_handle_is_per_process_and_not_pickled(tmp_path):
    store = open_store(write(tmp_path / "s.h5", {"r0": recording()}))
    _ = store.h5
    clone = pickle.loads(pickle.dumps(store))
    assert clone._h5 is None
    np.testing.assert_array_equal(clone.read("r0", "frame", 2), store.read("r0", "frame", 2))


class FrameSet(torch.utils.data.Dataset):
    def __init__(self, store):
        self.store = store

    def __len__(self):
        return 20

    def __getitem__(self, i):
        return torch.from_numpy(self.store.read("r0", "frame", i).astype(np.int64))


def test_frames_from_dataloader_workers(tmp_path):
    recs = {"r0": recording()}
    store = open_store(write(tmp_path / "s.h5", recs))
    _ = store.h5  # opened in the parent before the fork: workers must open their own
    dl = torch.utils.data.DataLoader(FrameSet(store), batch_size=5, num_workers=2)
    got = torch.cat(list(dl)).numpy()
    np.testing.assert_array_equal(got, recs["r0"]["frame"])


def test_error_inside_writer_leaves_nothing(tmp_path):
    path = tmp_path / "s.h5"
    with pytest.raises(RuntimeError):
        with StoreWriter(path, FRAMES) as w:
            w.add("r0", recording(), {"operator": "A", "tissue": "T150"})
            raise RuntimeError("crash")
    assert list(tmp_path.iterdir()) == []


def test_rewrite_keeps_old_store_until_commit(tmp_path):
    path = write(tmp_path / "s.h5", {"r0": recording()})
    with pytest.raises(DataValidationError):
        with StoreWriter(path, FRAMES) as w:
            bad = recording()
            bad["force"][3, 1] = np.nan
            w.add("r9", bad, {"operator": "A", "tissue": "T150"})
    assert open_store(path).recording_ids == ["r0"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.h5", "s.manifest.csv"]


def bad_case(name):
    rec = recording()
    if name == "missing":
        del rec["force"]
    elif name == "extra":
        rec["pressure"] = np.zeros(20, np.float32)
    elif name == "shape":
        rec["force"] = np.zeros((20, 2), np.float32)
    elif name == "dtype":
        rec["frame"] = rec["frame"].astype(np.float32)
    elif name == "nonfinite":
        rec["force"][7, 2] = np.inf
    elif name == "time":
        rec["time"][5] = rec["time"][4]
    elif name == "empty":
        rec = {k: v[:0] for k, v in rec.items()}
    elif name == "length":
        rec["force"] = rec["force"][:-1]
    return rec


@pytest.mark.parametrize(
    "case, field, words",
    [
        ("missing", "force", "missing"), ("extra", "pressure", "extra"), ("shape", "force", "shape"),
        ("dtype", "frame", "dtype"), ("nonfinite", "force", "sample 7"), ("time", "time", "sample 5"),
        ("empty", "time", "empty"), ("length", "force", "length"),
    ],
)
def test_writer_rejects_bad_recordings(tmp_path, case, field, words):
    path = tmp_path / "s.h5"
    with pytest.raises(DataValidationError) as err:
        with StoreWriter(path, FRAMES) as w:
            w.add("rec-7", bad_case(case), {"operator": "A", "tissue": "T150"})
    e = err.value
    assert (e.file, e.recording, e.field) == (str(path), "rec-7", field)
    assert words in str(e) and "rec-7" in str(e) and str(path) in str(e)
    assert not path.exists()


def _tamper(path, fn):
    with h5py.File(path, "r+") as h5:
        fn(h5)


@pytest.mark.parametrize(
    "tamper, field, recording, words",
    [
        (lambda h5: h5["recordings/r0/force"].__setitem__((4, 0), np.nan), "force", "r0", "non-finite"),
        (lambda h5: h5["recordings/r0"].__delitem__("force"), "force", "r0", "missing"),
        (lambda h5: h5.attrs.__setitem__("schema_version", 99), "schema_version", None, "unknown schema version"),
        (lambda h5: h5.attrs.__setitem__("family", "nonesuch"), "family", None, "unknown family"),
        (lambda h5: h5["recordings/r0"].create_dataset("junk", data=np.zeros(20)), "junk", "r0", "extra"),
    ],
)
def test_reader_validates_on_open(tmp_path, tamper, field, recording, words):
    path = write(tmp_path / "s.h5", {"r0": recording_ok()})
    _tamper(path, tamper)
    with pytest.raises(DataValidationError) as err:
        open_store(path)
    assert err.value.field == field and err.value.recording == recording
    assert words in str(err.value) and str(path) in str(err.value)


def recording_ok():
    return recording()


def test_reader_rejects_manifest_mismatch(tmp_path):
    path = write(tmp_path / "s.h5", {"r0": recording()})

    def fn(h5):
        del h5["manifest"]
        h5.create_dataset("manifest", data=json.dumps([{"recording_id": "r0"}, {"recording_id": "ghost"}]))

    _tamper(path, fn)
    with pytest.raises(DataValidationError, match="ghost"):
        open_store(path)


def test_truncated_and_foreign_files(tmp_path):
    path = write(tmp_path / "s.h5", {"r0": recording(200)})
    data = path.read_bytes()
    trunc = tmp_path / "trunc.h5"
    trunc.write_bytes(data[: len(data) // 3])
    with pytest.raises(DataValidationError, match="trunc.h5"):
        open_store(trunc)
    text = tmp_path / "notes.h5"
    text.write_text("time,force\n0,1\n")
    with pytest.raises(DataValidationError, match="not a readable HDF5"):
        open_store(text)
    with pytest.raises(DataValidationError, match="does not exist"):
        open_store(tmp_path / "missing.h5")
