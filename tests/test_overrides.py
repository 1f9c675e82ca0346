"""A list given for a dict node replaces the node (``model.inputs=[video,kinematics]`` where the
default is a dict of flags): in a variant's overrides and through train.py's argv rewrite."""

from __future__ import annotations

import pytest
from omegaconf import DictConfig, ListConfig, OmegaConf

from pipelines.overrides import apply_overrides, rewrite_list_overrides
from tests.conftest import ROOT, compose_cfg

CONF = ROOT / "conf"
PALPATION = ["dataset=palpation", "model=palpation/visual_inertial", "protocol=kfold_balanced"]


def test_apply_overrides_replaces_a_dict_by_a_list_and_merges_the_rest():
    cfg = OmegaConf.create({"model": {"inputs": {"video": True, "imu": True}, "lr": 1.0}, "tags": ["a"]})
    out = apply_overrides(cfg, ["model.inputs=[video,kinematics]", "model.lr=0.5", "tags=[b,c]"])
    assert isinstance(out.model.inputs, ListConfig) and list(out.model.inputs) == ["video", "kinematics"]
    assert out.model.lr == 0.5 and list(out.tags) == ["b", "c"]
    assert isinstance(cfg.model.inputs, DictConfig)                        # the input config is left as it was
    assert apply_overrides(cfg, ["model.inputs.imu=false"]).model.inputs == {"video": True, "imu": False}
    with pytest.raises(ValueError, match="key=value"):
        apply_overrides(cfg, ["model.inputs"])


def test_cli_rewrite_only_touches_lists_given_for_dict_nodes():
    argv = ["train.py", *PALPATION, "model.inputs=[video,kinematics]", "dataset.report_experiments=[x]", "size=smoke"]
    out = rewrite_list_overrides(argv, CONF, "train")
    assert out == ["train.py", *PALPATION, "~model.inputs", "+model.inputs=[video,kinematics]", "dataset.report_experiments=[x]", "size=smoke"]
    cfg = compose_cfg("train", out[1:])
    assert list(cfg.model.inputs) == ["video", "kinematics"] and list(cfg.dataset.report_experiments) == ["x"]
    # nothing to rewrite, or overrides that do not compose (a sweep): argv unchanged, Hydra reports the rest itself
    assert rewrite_list_overrides(["train.py", *PALPATION], CONF, "train") == ["train.py", *PALPATION]
    sweep = ["train.py", "-m", *PALPATION, "model.lr=1e-3,1e-4", "model.inputs=[video]"]
    assert rewrite_list_overrides(sweep, CONF, "train") == sweep
