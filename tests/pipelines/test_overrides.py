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
    flags = ["model.inputs.video=true", "model.inputs.imu=false", "model.inputs.modulus=false", "model.inputs.kinematics=true"]
    assert out == ["train.py", *PALPATION, *flags, "dataset.report_experiments=[x]", "size=smoke"]   # a dict of flags: its flags
    cfg = compose_cfg("train", out[1:])
    assert dict(cfg.model.inputs) == {"video": True, "imu": False, "modulus": False, "kinematics": True, "grey": 0, "only": None}
    assert list(cfg.dataset.report_experiments) == ["x"]
    # a name that is not one of the node's flags: the list replaces the node, as Hydra's ~key +key=[...]
    odd = rewrite_list_overrides(["train.py", *PALPATION, "model.inputs=[video,sound]"], CONF, "train")
    assert odd == ["train.py", *PALPATION, "~model.inputs", "+model.inputs=[video,sound]"]
    # nothing to rewrite, or overrides that do not compose (a sweep): argv unchanged, Hydra reports the rest itself
    assert rewrite_list_overrides(["train.py", *PALPATION], CONF, "train") == ["train.py", *PALPATION]
    sweep = ["train.py", "-m", *PALPATION, "model.lr=1e-3,1e-4", "model.inputs=[video]"]
    assert rewrite_list_overrides(sweep, CONF, "train") == sweep


def test_a_variants_flag_override_edits_a_node_given_as_a_list():
    """The ablation's variants switch inputs off by flag (model.inputs.imu=false): on a node given as a
    list the flag removes (false) or adds (true) the name; on the command line a list of flag names
    sets the flags, so each variant of the palpation ablation composes with the list form."""
    from pipelines.fold_loop import with_overrides

    cfg = OmegaConf.create({"model": {"inputs": ["video", "imu"]}})
    assert list(apply_overrides(cfg, ["model.inputs.imu=false"]).model.inputs) == ["video"]
    assert list(apply_overrides(cfg, ["model.inputs.modulus=false"]).model.inputs) == ["video", "imu"]
    assert list(apply_overrides(cfg, ["model.inputs.kinematics=true"]).model.inputs) == ["video", "imu", "kinematics"]
    assert list(apply_overrides(cfg, ["model.inputs.video=true"]).model.inputs) == ["imu", "video"]
    assert list(apply_overrides(cfg, ["model.inputs.only=[video]"]).model.inputs) == ["video"]
    # on the command line the list sets the flags, so every variant of the ablation composes with it
    from datasets.palpation.datamodule import inputs_from_config

    argv = rewrite_list_overrides(["train.py", "experiment=palpation_table3", "model.inputs=[video,imu]"], CONF, "train")
    composed = compose_cfg("train", argv[1:])
    got = {name: inputs_from_config(with_overrides(composed, tuple(v.overrides or ())).model.inputs)
           for name, v in composed.protocol.variants.items()}
    assert (got["all"].video, got["all"].imu, got["all"].modulus) == (True, True, False)
    assert (got["video_only"].video, got["video_only"].imu) == (True, False)
    assert (got["Ridge-IMU"].video, got["Ridge-IMU"].imu) == (False, True) and got["Ridge-Grey8"].grey == 8
