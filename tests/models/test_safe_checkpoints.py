"""Checkpoints a team can share: a crafted pickle put where each kind of checkpoint is expected is
refused with an error naming the file, and its payload (writing a marker file) never runs; the safe
formats round-trip; no loader in models/ pipelines/ datasets/ unpickles."""

from __future__ import annotations

import ast
import os
import pickle
import re

import joblib
import numpy as np
import pytest
import torch

from models.checkpoint_io import CheckpointRefusedError, load_lightning, load_npz_json, load_torch, save_npz_json
from models.palpation.baselines import PalpationBaseline
from models.perforation.risk_svm import RiskSVM
from models.scleral.warning_module import WarningModule
from models.suture.baselines import SutureBaseline
from tests.conftest import ROOT


class Payload:
    """Unpickling this runs ``os.system("touch <marker>")``."""

    def __init__(self, marker) -> None:
        self.marker = str(marker)

    def __reduce__(self):
        return (os.system, (f"touch '{self.marker}'",))


@pytest.fixture
def marker(tmp_path):
    m = tmp_path / "PWNED"
    # the payload does run when a plain unpickler meets it: the test below means something
    pickle.loads(pickle.dumps(Payload(tmp_path / "control")))
    assert (tmp_path / "control").exists()
    return m


def _pickle_file(path, obj) -> str:
    path.write_bytes(pickle.dumps(obj))
    return str(path)


@pytest.mark.parametrize("loader,name", [(PalpationBaseline.load, "baseline.npz"), (SutureBaseline.load, "baseline.npz"),
                                         (load_npz_json, "state.npz")])
def test_numpy_checkpoints_refuse_a_pickle(loader, name, tmp_path, marker):
    path = _pickle_file(tmp_path / name, {"kind": "mean", "state": Payload(marker)})
    with pytest.raises(CheckpointRefusedError, match=re.escape(path)):
        loader(path)
    assert not marker.exists()


def test_npz_with_an_object_array_is_refused(tmp_path, marker):
    path = tmp_path / "baseline.npz"
    with open(path, "wb") as f:
        np.savez(f, __json__=np.frombuffer(b"{}", dtype=np.uint8), state=np.array([Payload(marker)], dtype=object))
    with pytest.raises(CheckpointRefusedError, match="baseline.npz.*pickle"):
        PalpationBaseline.load(path)
    assert not marker.exists()


def test_svm_checkpoint_refuses_joblib_and_untrusted_types(tmp_path, marker):
    old = tmp_path / "best.joblib"
    joblib.dump({"svm": Payload(marker)}, old)          # what the fold loop used to write, with a payload
    with pytest.raises(CheckpointRefusedError, match=re.escape(str(old)) + ".*never loaded"):
        RiskSVM.load(old)
    renamed = tmp_path / "best.skops"
    renamed.write_bytes(old.read_bytes())
    with pytest.raises(CheckpointRefusedError, match="best.skops"):
        RiskSVM.load(renamed)
    import skops.io as sio

    forged = tmp_path / "forged.skops"
    sio.dump({"format": "surgforce.risk_svm/1", "settings": "{}", "scaler": None, "svc": Payload(marker)}, forged)
    with pytest.raises(CheckpointRefusedError, match="forged.skops.*not trusted"):
        RiskSVM.load(forged)
    assert not marker.exists()


def _lightning_file(path, marker) -> str:
    torch.save({"state_dict": {}, "hyper_parameters": {"net": "lstm", "payload": Payload(marker)}, "pytorch-lightning_version": "2.6.6"}, path)
    return str(path)


def test_torch_checkpoints_are_loaded_weights_only(tmp_path, marker, monkeypatch):
    path = _lightning_file(tmp_path / "best.ckpt", marker)
    with pytest.raises(CheckpointRefusedError, match=re.escape(path) + ".*weights-only"):
        load_lightning(WarningModule, path)
    with pytest.raises(CheckpointRefusedError, match=re.escape(path)):
        load_torch(path)
    # explicit weights_only=True: an environment forcing torch's old default does not turn it off
    monkeypatch.setenv("TORCH_FORCE_NO_WEIGHTS_ONLY_LOAD", "1")
    with pytest.raises(CheckpointRefusedError):
        load_lightning(WarningModule, path)
    assert not marker.exists()


def test_lightnings_own_loaders_default_to_weights_only(tmp_path, marker):
    """What Lightning 2.6 does under torch 2.14 when ``weights_only`` is not given (the fold loop's
    ``load_from_checkpoint`` and the resume path ``Trainer.fit(ckpt_path=...)``): torch's default, True."""
    import lightning as L

    path = _lightning_file(tmp_path / "last.ckpt", marker)
    with pytest.raises(pickle.UnpicklingError, match="Weights only load failed"):
        WarningModule.load_from_checkpoint(path, map_location="cpu")
    trainer = L.Trainer(accelerator="cpu", logger=False, enable_checkpointing=False, enable_progress_bar=False)
    with pytest.raises(pickle.UnpicklingError, match="Weights only load failed"):
        trainer.strategy.load_checkpoint(path)
    assert not marker.exists()


def test_safe_formats_round_trip(tmp_path):
    doc = {"kind": "ridge", "alphas": [0.1, 1.0], "state": {"W": np.arange(6.0).reshape(3, 2), "b": np.float32(0.5),
                                                             "val_mse": {0.1: 2.0, 1.0: 1.5}, "n": np.int64(3), "none": None}}
    back = load_npz_json(save_npz_json(tmp_path / "x.npz", doc))
    np.testing.assert_array_equal(back["state"]["W"], doc["state"]["W"])
    assert back["state"]["val_mse"] == {0.1: 2.0, 1.0: 1.5} and back["state"]["b"] == 0.5 and back["state"]["n"] == 3
    assert back["state"]["none"] is None and back["alphas"] == [0.1, 1.0]
    assert [p.name for p in tmp_path.iterdir()] == ["x.npz"]           # written through a temporary file, renamed
    with pytest.raises(TypeError, match="Payload"):
        save_npz_json(tmp_path / "y.npz", {"x": Payload("nothing")})

    rng = np.random.default_rng(0)
    X = rng.normal(size=(120, 6))
    y = (X[:, 0] > 0).astype(int) + (X[:, 0] > 1)
    svm = RiskSVM(C=2.0, columns=[0, 2]).fit(X, y)
    svm.meta = {"front_end": {"k_bar": 0.8}, "grid": [{"C": 2.0, "gamma": "scale", "val_balanced_accuracy": 0.9}]}
    back = RiskSVM.load(svm.save(tmp_path / "best.skops"))
    np.testing.assert_array_equal(back.predict(X), svm.predict(X))
    assert back.columns == [0, 2] and back.meta == svm.meta and back.predict_one(X[3]) == svm.predict(X[3:4])[0]


def test_no_loader_unpickles():
    """Static check of the code base: no pickle / joblib loads, every torch.load is weights_only=True,
    every np.load leaves allow_pickle off."""
    offenders = []
    for pkg in ("models", "pipelines", "datasets"):
        for p in (ROOT / pkg).rglob("*.py"):
            for node in ast.walk(ast.parse(p.read_text())):
                if not isinstance(node, ast.Call):
                    continue
                f = ast.unparse(node.func)
                kw = {k.arg: ast.unparse(k.value) for k in node.keywords}
                bad = (f in ("pickle.load", "pickle.loads", "joblib.load", "cloudpickle.load", "cloudpickle.loads")
                       or (f == "torch.load" and kw.get("weights_only") != "True")
                       or (f == "np.load" and kw.get("allow_pickle", "False") != "False")
                       or (f.endswith(".load_from_checkpoint") and kw.get("weights_only") != "True"))
                if bad:
                    offenders.append(f"{p.relative_to(ROOT)}:{node.lineno}: {ast.unparse(node)}")
    assert offenders == []
