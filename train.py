"""Train and evaluate one experiment over its protocol's folds (Hydra entry point).

    python train.py experiment=<recipe in conf/experiment>
    python train.py experiment=<recipe> size=smoke trainer.max_epochs=2     # any override, Hydra syntax

A data or config error prints its located message and exits with status 1 (HYDRA_FULL_ERROR=1: with the traceback).
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path

import hydra
from omegaconf import DictConfig

from datasets.store.errors import user_errors_without_traceback
from pipelines.fold_loop import check_objective, objective, run_experiment
from pipelines.overrides import rewrite_list_overrides
from pipelines.trainer import set_torch_threads

log = logging.getLogger("train")

CONF_DIR = Path(__file__).resolve().parent / "conf"


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float:
    """Returns the metric a sweeper optimises (``cfg.optimize_metric``, set per dataset)."""
    with user_errors_without_traceback(log, f"experiment {cfg.get('name')}"):
        set_torch_threads(cfg.get("torch_threads"))
        check_objective(str(cfg.optimize_metric))
        metrics = run_experiment(cfg)
        log.info("%s: %s", cfg.name, {k: round(v, 4) for k, v in metrics.items() if k.endswith(".mean") and "." not in k[:-5]})
        return objective(metrics, cfg.optimize_metric)


if __name__ == "__main__":
    sys.argv = rewrite_list_overrides(sys.argv, CONF_DIR, "train")  # key=[...] for a dict node
    main()
