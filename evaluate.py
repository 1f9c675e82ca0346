"""Evaluate without retraining (Hydra entry point); the modes are the family's reports.

    python evaluate.py mode=tables                          # scleral tables from the runs logged in mlflow
    python evaluate.py mode=replay                          # scleral closed-loop replay: Tables I-III
    python evaluate.py mode=checkpoint checkpoint.path=checkpoints/scleral_lstm_h500/holdout/best.ckpt
    python evaluate.py dataset=perforation mode=tables      # perforation Table I and model comparison
    python evaluate.py dataset=perforation mode=exploration # perforation exploration study: Table II
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

log = logging.getLogger("evaluate")


@hydra.main(version_base="1.3", config_path="conf", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    from pipelines.families import FAMILIES

    reports = FAMILIES.build(cfg.dataset.family).reports
    if cfg.mode not in reports:
        raise SystemExit(f"unknown mode '{cfg.mode}' for family '{cfg.dataset.family}'; valid: {', '.join(reports)}")
    try:
        reports[cfg.mode](cfg)
    except Exception:
        log.exception("evaluate mode=%s failed", cfg.mode)
        raise


if __name__ == "__main__":
    main()
