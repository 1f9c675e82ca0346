"""Every experiment config composes with the real root configs; bad choices fail clearly."""

from pathlib import Path

import pytest
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf

from tests.conftest import CONF, compose_cfg

EXPERIMENTS = sorted(p.stem for p in (Path(CONF) / "experiment").glob("*.yaml"))


@pytest.mark.parametrize("exp", EXPERIMENTS)
def test_experiment_composes_and_resolves(exp, tmp_path):
    cfg = compose_cfg("train", [f"experiment={exp}", "size=smoke", f"paths.root={tmp_path}"])
    data = OmegaConf.to_container(cfg, resolve=True)
    assert data["name"] == exp
    assert data["dataset"]["store"].endswith(f"{data['dataset']['name']}_smoke.h5")
    assert data["paths"]["checkpoint_dir"].endswith(f"checkpoints/{exp}")
    assert data["trainer"]["_target_"] == "lightning.Trainer"


@pytest.mark.parametrize("root,overrides", [
    ("evaluate", []), ("import", []), ("evaluate", ["dataset=perforation", "mode=exploration"]),
    ("import", ["dataset=perforation", "importer=perforation"]),
])
def test_other_roots_compose(root, overrides, tmp_path):
    cfg = compose_cfg(root, [f"paths.root={tmp_path}", *overrides])
    OmegaConf.to_container(cfg, resolve=True)


@pytest.mark.parametrize("group", ["trainer=gpu", "trainer=ddp", "trainer=ddp_cpu", "tracking=server", "protocol=kfold_user", "model=kalman",
                                   "dataset=perforation model=svm_rbf protocol=kfold_demonstration", "dataset=perforation model=risk_gru"])
def test_groups_compose(group):
    OmegaConf.to_container(compose_cfg("train", group.split()), resolve=True)


def test_unknown_choice_lists_the_valid_ones():
    with pytest.raises(ConfigCompositionException) as err:
        compose_cfg("train", ["model=transformer"])
    assert "lstm" in str(err.value.__cause__ or err.value) or "Available options" in str(err.value.__cause__ or err.value)
