"""Shared fixtures: a smoke-size simulated store, composed configs with temporary paths."""

from __future__ import annotations

import os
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

if os.environ.get("PYTEST_XDIST_WORKER"):
    # one intra-op thread per pytest-xdist worker (make test runs one per core): two workers of two threads
    # each on two cores wait on each other's threads (a CPU benchmark of the GPU check: 8 s alone, 68 s so)
    import torch

    torch.set_num_threads(1)


def pytest_collection_modifyitems(config, items):
    """The tests marked slow first, the quick ones after (a stable sort: the same order in every xdist
    worker): ``make test`` hands out their files in this order (``--dist loadfile --no-loadscope-reorder``),
    so quick files fill the end of the run instead of one long test leaving the other worker idle."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


def compose_cfg(config_name: str, overrides: list[str], return_hydra_config: bool = False):
    with initialize_config_dir(config_dir=CONF, version_base="1.3"):
        return compose(config_name=config_name, overrides=overrides, return_hydra_config=return_hydra_config)


def evaluate_in_process(overrides: list[str]) -> None:
    """``python evaluate.py <overrides>`` inside this process: the body of its Hydra entry point on the
    composed config, without an interpreter's start-up (seconds of imports). A user error ends it with
    ``SystemExit(1)`` after logging its message, as on the command line. For the later steps of a
    chain whose first steps start the real command lines."""
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import open_dict

    import evaluate

    cfg = compose_cfg("evaluate", overrides, return_hydra_config=True)
    HydraConfig.instance().set_config(cfg)   # what the command line overrode, as a Hydra job knows it (pipelines/size_settings.py)
    with open_dict(cfg):
        del cfg["hydra"]
    try:
        evaluate.main.__wrapped__(cfg)
    finally:
        HydraConfig.instance().cfg = None


def assert_distributed_batches_keep_their_size(loader, batch_size: int) -> None:
    """``loader`` as Lightning rebuilds it for rank 0 of a two-process DDP run (its own sampler
    injection, ``_update_dataloader``): half the items, still in batches of ``batch_size``."""
    import math

    from lightning.pytorch.utilities.data import _update_dataloader
    from torch.utils.data import DistributedSampler

    n = len(loader.dataset)
    shard = _update_dataloader(loader, DistributedSampler(loader.dataset, num_replicas=2, rank=0, shuffle=False))
    assert len(shard) == math.ceil(math.ceil(n / 2) / batch_size), (len(shard), n, batch_size)
    assert len(next(iter(shard))["y"]) == min(batch_size, math.ceil(n / 2))


def tmp_overrides(tmp: Path) -> list[str]:
    return [f"paths.root={tmp}", f"tracking.uri=sqlite:///{tmp}/mlflow.db"]


@pytest.fixture(scope="session")
def smoke_store(tmp_path_factory) -> Path:
    """The smoke-size scleral store (simulated once per test session)."""
    from datasets.scleral.generate import simulate_store

    path = tmp_path_factory.mktemp("store") / "scleral_smoke.h5"
    return simulate_store(path, "U0", 6, ["U1", "U2"], 1, seed=0, progress=False)
