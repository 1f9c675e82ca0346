"""Evaluate without retraining (Hydra entry point); the modes are the family's reports.

    python evaluate.py dataset=<family> mode=tables     # the family's tables again from the runs in mlflow
    python evaluate.py dataset=<family> mode=<study>    # a family's study (e.g. a closed-loop study)
    python evaluate.py dataset=<family> mode=export checkpoint.path=<ckpt>   # TorchScript + ONNX of the
                                                        # checkpoint's online predictor (pipelines/export.py)

(docs/running.md's recipes list every family's modes)

A family's modes are the ``reports`` of its adapter (``pipelines/families/<family>/adapter.py``);
their settings are in ``conf/studies/<family>.yaml``.
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

from core.errors import ConfigError
from pipelines.job_key import register_resolver

register_resolver()   # ${job_key:...} of conf/paths, before Hydra composes (also in a launcher's worker, which imports this file)
log = logging.getLogger("evaluate")



@hydra.main(version_base="1.3", config_path="conf", config_name="evaluate")
def main(cfg: DictConfig) -> None:
    from core.errors import user_errors_without_traceback
    from pipelines.config_checks import check_size

    with user_errors_without_traceback(log, f"evaluate mode={cfg.mode}"):
        if cfg.mode != "export":
            check_size(cfg)   # before the imports below (seconds)
    from pipelines.families.base import load_family
    from pipelines.quiet import quiet_logs
    from pipelines.trainer import set_torch_threads

    quiet_logs()
    with user_errors_without_traceback(log, f"evaluate mode={cfg.mode}"):
        set_torch_threads(cfg.get("torch_threads"))
        if cfg.mode == "export":   # every family's, through its pipelines/families/<family>/export.py
            from pipelines.export import run_export

            run_export(cfg)
            return
        reports = load_family(cfg.dataset).reports
        if cfg.mode not in reports:
            raise ConfigError(f"unknown mode '{cfg.mode}' for family '{cfg.dataset.family}'; valid: {', '.join([*reports, 'export']) or '(none)'}")
        reports[cfg.mode](cfg)


if __name__ == "__main__":
    main()
