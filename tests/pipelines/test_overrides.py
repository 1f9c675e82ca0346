"""A variant's overrides (``key=value``, Hydra's dotlist) merge into the composed config in order,
and each variant of the palpation ablation composes with the inputs switched on the command line
(``model.inputs``' one form: its flags)."""

from __future__ import annotations

import pytest
from omegaconf import OmegaConf

from pipelines.overrides import apply_overrides
from tests.conftest import compose_cfg


def test_apply_overrides_merges_in_order_and_leaves_the_input_alone():
    cfg = OmegaConf.create({"model": {"inputs": {"video": True, "imu": True}, "lr": 1.0}, "tags": ["a"]})
    out = apply_overrides(cfg, ["model.inputs.imu=false", "model.lr=0.5", "tags=[b,c]", "model.lr=0.25"])
    assert out.model.inputs == {"video": True, "imu": False} and out.model.lr == 0.25 and list(out.tags) == ["b", "c"]
    assert cfg.model.inputs.imu is True and cfg.model.lr == 1.0          # the input config is left as it was
    assert apply_overrides(cfg, []) is cfg
    with pytest.raises(ValueError, match="key=value"):
        apply_overrides(cfg, ["model.inputs"])


def test_the_ablations_variants_compose_with_inputs_switched_on_the_command_line():
    from datasets.palpation.datamodule import inputs_from_config
    from pipelines.fold_loop import with_overrides

    composed = compose_cfg("train", ["experiment=palpation_table3", "model.inputs.modulus=false"])
    got = {name: inputs_from_config(with_overrides(composed, tuple(v.overrides or ())).model.inputs)
           for name, v in composed.protocol.variants.items()}
    assert (got["all"].video, got["all"].imu, got["all"].modulus) == (True, True, False)
    assert got["no_imu"].used == ("video",) and got["video_only"].used == ("video",)
    assert (got["Ridge-IMU"].video, got["Ridge-IMU"].imu) == (False, True) and got["Ridge-Grey8"].grey == 8
