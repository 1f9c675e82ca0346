"""A robot's tool kinematics as a palpation input (issue 11): the simulated pose stream, inputs as
any non-empty subset of video / IMU / kinematics / modulus, a refusal that names the override, and
training on a store with kinematics and no IMU."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from datasets.palpation.datamodule import InputSpec, MissingInputError, input_spec, inputs_from_config, missing_input
from datasets.palpation.generate import recording_plan, recording_seed
from datasets.palpation.schema import PALPATION_SCHEMA
from datasets.palpation.simulator import KINEMATICS_COLUMNS, simulate_recording
from datasets.store.reader import open_store
from datasets.store.writer import StoreWriter
from models.palpation.net import PalpationNet


def test_simulated_kinematics_are_the_tools_pose_and_change_nothing_else():
    plain, meta0 = simulate_recording("T120", "bimanual", "O2", 2.0, 7, frame_size=16)
    with_kin, meta = simulate_recording("T120", "bimanual", "O2", 2.0, 7, frame_size=16, kinematics=True)
    for k, v in plain.items():
        assert np.array_equal(v, with_kin[k]), k        # the default store does not change
    kin = with_kin["kinematics"]
    assert kin.shape == (len(with_kin["imu_time"]), 12) and meta["kinematics_columns"].split() == list(KINEMATICS_COLUMNS)
    col = {c: kin[:, i] for i, c in enumerate(KINEMATICS_COLUMNS)}
    dt = float(np.diff(with_kin["kin_time"])[0])
    assert col["left_vz"] == pytest.approx(np.gradient(col["left_z"], dt).astype(np.float32), rel=1e-4, abs=1e-3)
    # the right tool indents (z < 0) where the force is; the left rests at its height
    assert col["right_z"].min() < col["right_z"].max() - 0.5 and "has_kinematics" not in meta0


def test_inputs_any_subset_by_their_flags():
    assert input_spec(video=False, imu=False, modulus=False, kinematics=True) == InputSpec(video=False, imu=False, modulus=False, grey=0, kinematics=True)
    assert input_spec(imu=False, modulus=False, kinematics=True).used == ("video", "kinematics")
    assert input_spec(video=False).used == ("imu", "modulus") and input_spec().used == ("video", "imu", "modulus")
    B, T = 2, 5
    full = {"video": torch.randn(B, T, 7), "imu": torch.randn(B, T, 18), "kinematics": torch.randn(B, T, 4), "modulus": torch.randn(B)}
    for used in (("kinematics",), ("video", "kinematics"), ("imu", "kinematics", "modulus"), ("modulus",), ("video",)):
        net = PalpationNet(7 * ("video" in used), 18 * ("imu" in used), "modulus" in used, "bilstm", 4, 8, 1, 0.0, 4 * ("kinematics" in used))
        out = net(*(full[k] if k in used else None for k in ("video", "imu", "modulus", "kinematics")), steps=T)
        assert out.shape == (B, T, 1)
    with pytest.raises(ValueError, match="at least one input"):
        PalpationNet(0, 0, False)


KINEMATICS_ONLY = ["model.inputs.kinematics=true", "model.inputs.video=false", "model.inputs.imu=false", "model.inputs.modulus=false"]


def test_model_inputs_has_one_form_its_flags():
    """``model.inputs`` is the node of flags, read by the datamodule config (``inputs_from_config``); a
    list in its place is refused naming the flag form, a misspelt flag naming the valid ones."""
    assert inputs_from_config(None) == InputSpec() == inputs_from_config({"video": True, "imu": True, "modulus": True})
    assert inputs_from_config({"imu": False}).used == ("video", "modulus")                  # a flag: the rest as default
    with pytest.raises(ValueError, match=r"model.inputs is a node of flags .*model.inputs.kinematics=true"):
        inputs_from_config(["kinematics"])
    with pytest.raises(KeyError, match=r"unknown flag\(s\) \['vidoe'\]"):
        inputs_from_config({"vidoe": False})
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from tests.conftest import compose_cfg

    base = ["dataset=palpation", "model=palpation/visual_inertial"]
    for overrides, used in ((["model.inputs.imu=false"], ("video", "modulus")), (KINEMATICS_ONLY, ("kinematics",)),
                            (["model.inputs.kinematics=true", "model.inputs.imu=false", "model.inputs.modulus=false"], ("video", "kinematics"))):
        cfg = compose_cfg("train", [*base, *overrides])
        assert instantiate(cfg.datamodule.inputs).used == used, overrides
    assert OmegaConf.select(compose_cfg("train", base), "datamodule.inputs.node.video") is True


def kinematics_store(path: Path, duration_s: float = 3.0, imu: bool = False) -> Path:
    """Two recordings per task and tissue (two operators) with video, kinematics and (optionally) IMU."""
    with StoreWriter(path, PALPATION_SCHEMA) as w:
        for op, tissue, task, rep in recording_plan(["O1", "O2"], 2):
            ch, meta = simulate_recording(tissue, task, op, duration_s, recording_seed(0, op, tissue, task, rep), 16, kinematics=True)
            if not imu:
                for k in ("imu_time", "imu_left", "imu_right"):
                    ch.pop(k)
                meta["has_imu"] = False
            w.add(f"{op}-{tissue}-{task}-{rep:02d}", ch, {**meta, "source": "test"})
    return path


def test_missing_input_names_the_override(tmp_path):
    from omegaconf import OmegaConf

    from pipelines.families.palpation.adapter import PalpationFamily
    from pipelines.protocols import Fold

    store = open_store(kinematics_store(tmp_path / "k.h5", 1.0))
    ids = list(store.manifest["recording_id"])
    err = missing_input(store, ids, InputSpec())
    assert isinstance(err, MissingInputError) and err.override == "model.inputs.imu=false" and "model.inputs.imu=false" in str(err)
    assert missing_input(store, ids, input_spec(imu=False, kinematics=True)) is None
    cfg = OmegaConf.create({"datamodule": {"inputs": {"_target_": "datasets.palpation.datamodule.input_spec", "video": True, "imu": True,
                                                      "modulus": True, "grey": 0, "kinematics": False}}})
    fold = Fold(name="f0", train=tuple(ids[:10]), val=tuple(ids[10:12]), test=tuple(ids[12:]))
    assert "model.inputs.imu=false" in PalpationFamily().skip_reason(cfg, store, fold)
    cfg.datamodule.inputs.update(video=False, imu=False, modulus=False, kinematics=True)
    assert PalpationFamily().skip_reason(cfg, store, fold) is None


@pytest.mark.parametrize("inputs", [KINEMATICS_ONLY, ["model.inputs.kinematics=true", "model.inputs.imu=false", "model.inputs.modulus=false"]])
@pytest.mark.slow
def test_trains_on_a_store_with_kinematics_and_no_imu(tmp_path, inputs):
    from pipelines.fold_loop import run_experiment
    from tests.conftest import compose_cfg, tmp_overrides

    store = kinematics_store(tmp_path / "kin.h5")
    args = ["dataset=palpation", "model=palpation/visual_inertial", "protocol=kfold_balanced", "protocol.n_splits=2",
                                "name=kin", "size=smoke", f"dataset.store={store}", "dataset.simulate_if_missing=false",
                                *inputs, "model.backbone=resnet18", "model.weights=none", "model.input_size=32", "trainer.max_epochs=2",
                                "trainer.enable_progress_bar=false", *tmp_overrides(tmp_path)]
    cfg = compose_cfg("train", args)
    agg = run_experiment(cfg)
    assert np.isfinite(agg["r2_fz.mean"]) and np.isfinite(agg["val/r2_fz.mean"]) and agg["rmse_fz.mean"] > 0
