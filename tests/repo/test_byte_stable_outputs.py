"""A rerun in another checkout writes the same bytes: checkpoints name their files relative to their
folder, and no run id, commit or absolute path reaches a DVC output (they go to the provenance
files beside them), so ``dvc.lock`` is unchanged after a fresh-clone ``dvc repro``."""

from __future__ import annotations

import hashlib
import shutil

import pytest
import torch

from models.scleral.warning_module import WarningModule
from pipelines.stages import Stage, run_stages
from pipelines.trainer import RelocatableCheckpoint
from tests.models.test_training_recipe import _Dm, _stage_config


def _md5(path) -> str:
    return hashlib.md5(path.read_bytes()).hexdigest()


def _fit(tmp_path, folder):
    cfg, run_id = _stage_config(tmp_path, max_epochs=2)
    torch.manual_seed(0)
    stage = Stage("warn", lambda f: WarningModule("lstm", {"hidden_size": 8, "fc_sizes": [8]}, n_features=3, lr=1e-2))
    run_stages(cfg, [stage], _Dm(), 0, run_id, folder, resume=False)
    return folder


@pytest.mark.slow
def test_checkpoints_of_two_checkouts_are_byte_identical_and_name_no_folder(tmp_path):
    a = _fit(tmp_path / "a", tmp_path / "a" / "clone_one" / "fold")
    b = _fit(tmp_path / "b", tmp_path / "b" / "second_clone" / "fold")
    for name in ("best.ckpt", "last.ckpt", "stage.json", "convergence.json"):
        assert _md5(a / name) == _md5(b / name), name
    raw = (a / "last.ckpt").read_bytes()
    assert b"clone_one" not in raw and str(tmp_path).encode() not in raw
    state = next(v for k, v in torch.load(a / "last.ckpt", weights_only=False)["callbacks"].items() if "Checkpoint" in k)
    assert state["dirpath"] == "." and state["best_model_path"] == "best.ckpt" and state["last_model_path"] == "last.ckpt"


def test_a_moved_checkpoint_folder_restores_its_best_score_and_paths(tmp_path):
    old = tmp_path / "old"
    old.mkdir()
    saver = RelocatableCheckpoint(dirpath=str(old), filename="best", monitor="val_loss")
    saver.best_model_path, saver.last_model_path = str(old / "best.ckpt"), str(old / "last.ckpt")
    saver.best_model_score = torch.tensor(0.25)
    saver.best_k_models = {str(old / "best.ckpt"): torch.tensor(0.25)}
    state = saver.state_dict()
    shutil.move(str(old), str(tmp_path / "new"))
    loader = RelocatableCheckpoint(dirpath=str(tmp_path / "new"), filename="best", monitor="val_loss")
    loader.load_state_dict(state)
    assert float(loader.best_model_score) == 0.25   # Lightning's own callback drops it when the folder moved
    assert loader.best_model_path == str(tmp_path / "new" / "best.ckpt") and loader.last_model_path == str(tmp_path / "new" / "last.ckpt")
    assert list(loader.best_k_models) == [str(tmp_path / "new" / "best.ckpt")]


@pytest.mark.slow
def test_an_svm_checkpoint_is_the_same_bytes_on_every_save_and_loads_the_same_model(tmp_path, monkeypatch):
    import time

    import numpy as np

    from models.perforation.risk_svm import RiskSVM

    rng = np.random.default_rng(0)
    x = rng.normal(size=(120, 3))
    y = (x[:, 0] + 0.3 * rng.normal(size=120) > 0).astype(int) + (x[:, 1] > 1.2)
    svm = RiskSVM(C=3.0, gamma="scale", class_weight=[1.0, 2.0, 4.0], columns=[0, 1, 2])
    svm.fit(x, y)
    a = svm.save(tmp_path / "a" / "best.skops")
    loaded = RiskSVM.load(a)   # the same model in other objects (other memory addresses, which skops names entries by)
    monkeypatch.setattr(time, "time", lambda: 2e9)   # and saved at another time
    b = loaded.save(tmp_path / "b" / "best.skops")
    assert _md5(a) == _md5(b)
    np.testing.assert_array_equal(loaded.svc.decision_function(loaded.scaler.transform(x)), svm.svc.decision_function(svm.scaler.transform(x)))

