"""Shared fixtures: a smoke-size simulated store, composed configs with temporary paths."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))
CONF = str(ROOT / "conf")

from pipelines.job_key import register_resolver  # noqa: E402

register_resolver()   # the ${job_key:...} resolver that conf/paths uses, as train.py and evaluate.py register it


def compose_cfg(config_name: str, overrides: list[str]):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose(config_name=config_name, overrides=overrides)


def tmp_overrides(tmp: Path) -> list[str]:
    return [f"paths.root={tmp}", f"tracking.uri=sqlite:///{tmp}/mlflow.db"]


@pytest.fixture(scope="session")
def smoke_store(tmp_path_factory) -> Path:
    """The smoke-size scleral store (simulated once per test session)."""
    from datasets.scleral.generate import simulate_store

    path = tmp_path_factory.mktemp("store") / "scleral_smoke.h5"
    return simulate_store(path, "U0", 6, ["U1", "U2"], 1, seed=0, progress=False)
