"""Train and evaluate one experiment over its protocol's folds (Hydra entry point).

    python train.py experiment=<recipe in conf/experiment>
    python train.py experiment=<recipe> size=smoke trainer.max_epochs=2     # any override, Hydra syntax
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

from pipelines.fold_loop import objective, run_experiment

log = logging.getLogger("train")


@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float:
    """Returns the metric a sweeper optimises (``cfg.optimize_metric``, set per dataset)."""
    try:
        metrics = run_experiment(cfg)
    except Exception:
        log.exception("experiment %s failed", cfg.get("name"))
        raise
    key = cfg.optimize_metric
    log.info("%s: %s", cfg.name, {k: round(v, 4) for k, v in metrics.items() if k.endswith(".mean") and "." not in k[:-5]})
    return objective(metrics, key)


if __name__ == "__main__":
    main()
