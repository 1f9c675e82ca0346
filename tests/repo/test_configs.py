"""Every experiment config composes with the real root configs; bad choices fail clearly."""

import inspect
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
    assert data["paths"]["checkpoint_dir"].endswith(f"checkpoints/{data['dataset']['family']}/{exp}")
    assert data["paths"]["headline_file"].endswith(f"reports/metrics/headline/{data['dataset']['family']}/{exp}.json")
    assert data["trainer"]["_target_"] == "lightning.Trainer"
    check_protocol_tree(data["protocol"])   # every key is one its protocol takes (no typo passes silently)
    assert check_targets(data, "cfg") >= 3  # the trainer, the logger, the datamodule or model at least


def check_targets(node, where: str) -> int:
    """Every ``_target_`` node under ``node`` names an importable callable that takes each of the
    node's settings by name (what ``instantiate`` passes); the number of such nodes."""
    from hydra.utils import get_object

    count = 0
    if isinstance(node, dict):
        if "_target_" in node:
            params = inspect.signature(get_object(node["_target_"])).parameters
            if not any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
                unknown = sorted(k for k in node if not k.startswith("_") and k not in params)
                assert not unknown, f"{where}: {node['_target_']} takes no {unknown}"
            count += 1
        count += sum(check_targets(v, f"{where}.{k}") for k, v in node.items())
    elif isinstance(node, list):
        count += sum(check_targets(v, f"{where}[{i}]") for i, v in enumerate(node))
    return count


def check_protocol_tree(protocol: dict) -> None:
    from pipelines.protocols import check_protocol_settings

    settings = {k: v for k, v in protocol.items() if k not in ("name", "train_fraction")}
    check_protocol_settings(protocol["name"], settings)
    if protocol["name"] == "variants" and protocol["base"] != "???":   # ???: the experiment gives the base
        check_protocol_tree(protocol["base"])
        for variant in (protocol.get("variants") or {}).values():
            if (variant or {}).get("protocol"):
                check_protocol_tree(variant["protocol"])


@pytest.mark.parametrize("name", sorted(p.stem for p in (Path(CONF) / "protocol").glob("*.yaml")))
def test_every_protocol_config_takes_only_its_protocols_settings(name):
    check_protocol_tree(OmegaConf.to_container(OmegaConf.load(Path(CONF) / "protocol" / f"{name}.yaml")))


def test_a_misspelt_protocol_setting_is_refused_naming_the_valid_ones():
    import pandas as pd

    from core.errors import ConfigError
    from pipelines.protocols import build_folds

    manifest = pd.DataFrame({"recording_id": [f"r{i}" for i in range(6)], "user": list("aabbcc")})
    with pytest.raises(ConfigError, match=r"protocol 'group_kfold' has no setting 'n_split'; its settings: group_col, n_splits"):
        build_folds(manifest, {"name": "group_kfold", "group_col": "user", "n_split": 3}, seed=0)
    with pytest.raises(ConfigError, match=r"needs the setting\(s\) group_col"):
        build_folds(manifest, {"name": "group_kfold", "n_splits": 3}, seed=0)
    assert len(build_folds(manifest, {"name": "group_kfold", "group_col": "user", "n_splits": 3, "val_fraction": 0.0}, seed=0)) == 3


@pytest.mark.parametrize("root,overrides", [
    ("evaluate", []), ("import", []), ("evaluate", ["dataset=perforation", "mode=exploration"]),
    ("import", ["dataset=perforation", "importer=perforation"]),
])
def test_other_roots_compose(root, overrides, tmp_path):
    cfg = compose_cfg(root, [f"paths.root={tmp_path}", *overrides])
    OmegaConf.to_container(cfg, resolve=True)


@pytest.mark.parametrize("group", ["trainer=gpu", "trainer=ddp", "trainer=ddp_cpu", "tracking=server", "protocol=kfold_user", "model=scleral/kalman",
                                   "dataset=perforation model=perforation/svm_rbf protocol=kfold_demonstration", "dataset=perforation model=perforation/gru"])
def test_groups_compose(group):
    OmegaConf.to_container(compose_cfg("train", group.split()), resolve=True)


def test_unknown_choice_names_the_missing_config():
    with pytest.raises(ConfigCompositionException) as err:
        compose_cfg("train", ["model=scleral/transformer"])
    assert "model/scleral/transformer" in str(err.value.__cause__ or err.value)


def test_model_of_another_family_is_refused_naming_the_valid_ones():
    from pipelines.families.base import check_model_family

    cfg = compose_cfg("train", ["dataset=palpation", "model=scleral/lstm"])
    with pytest.raises(ValueError) as err:
        check_model_family(cfg)
    assert "palpation/visual_inertial" in str(err.value) and "'scleral'" in str(err.value)
    check_model_family(compose_cfg("train", ["dataset=palpation", "model=palpation/visual_inertial"]))


MODELS = sorted(str(p.relative_to(Path(CONF) / "model").with_suffix("")) for p in (Path(CONF) / "model").rglob("*.yaml"))


@pytest.mark.parametrize("model", MODELS)
def test_every_model_sits_in_its_family_folder(model):
    cfg = compose_cfg("train", [f"dataset={model.split('/')[0]}", f"model={model}"])
    assert cfg.model.family == model.split("/")[0]
