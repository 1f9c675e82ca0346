"""Evaluate without retraining (Hydra entry point).

    python evaluate.py mode=tables        # tables from the runs already logged in mlflow
    python evaluate.py mode=replay        # closed-loop replay study: Tables I-III
    python evaluate.py mode=checkpoint checkpoint.path=checkpoints/scleral_lstm_h500/holdout/best.ckpt
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

from pipelines.reports import evaluate_checkpoint, replay_study, tables_from_runs

log = logging.getLogger("evaluate")
MODES = {"tables": tables_from_runs, "replay": replay_study, "checkpoint": evaluate_checkpoint}


@hydra.main(version_base="1.3", config_path="conf", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    if cfg.mode not in MODES:
        raise SystemExit(f"unknown mode '{cfg.mode}'; valid: {', '.join(MODES)}")
    try:
        MODES[cfg.mode](cfg)
    except Exception:
        log.exception("evaluate mode=%s failed", cfg.mode)
        raise


if __name__ == "__main__":
    main()
