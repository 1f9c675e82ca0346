"""The studies pipeline (studies/dvc.yaml, outside make repro): every experiment a stage trains exists and
composes, every stage writes under studies/, and no experiment is in both pipelines' training stages."""

from __future__ import annotations

import re

import pytest
import yaml

from tests.conftest import ROOT, compose_cfg


def _commands(dvc_file):
    stages = yaml.safe_load((ROOT / dvc_file).read_text())["stages"]
    return {name: (st.get("do", st)["cmd"], st.get("do", st)) for name, st in stages.items()}


@pytest.mark.slow
def test_studies_stages_train_existing_experiments_into_studies():
    for name, (cmd, st) in _commands("studies/dvc.yaml").items():
        for out in st["outs"]:
            assert out.startswith("studies/"), (name, out)
        loops = re.findall(r"for e in ([a-z0-9_ ]+);", cmd)
        for exp in set(re.findall(r"experiment=([A-Za-z0-9_]+)", cmd)) | set(loops[0].split() if loops else []):
            assert (ROOT / "conf/experiment" / f"{exp}.yaml").exists(), (name, exp)
            cfg = compose_cfg("train", [f"experiment={exp}", "size=smoke"])
            assert cfg.name == exp


def test_no_experiment_in_both_pipelines():
    stages = yaml.safe_load((ROOT / "dvc.yaml").read_text())["stages"].values()
    main = " ".join(cmd for cmd, _ in _commands("dvc.yaml").values())
    main += " " + " ".join(str(x) for st in stages for x in st.get("foreach", []))
    for exp in ("suture_table2_imagenet", "scleral_kfold_lstm_h500", "scleral_kfold_threshold_tuned_h500", "palpation_table2_backbones"):
        assert exp not in main, exp
