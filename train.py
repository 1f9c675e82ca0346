"""Train and evaluate one experiment over its protocol's folds (Hydra entry point).

    python train.py experiment=<recipe in conf/experiment>
    python train.py experiment=<recipe> size=smoke trainer.max_epochs=2     # any override, Hydra syntax
    python train.py experiment=<recipe> hparams_search=<family>              # an Optuna study (conf/hparams_search)

A data or config error prints its located message and exits with status 1 (HYDRA_FULL_ERROR=1: with the traceback).
"""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

from pipelines.job_key import register_resolver

register_resolver()   # ${job_key:...} of conf/paths, before Hydra composes (also in a launcher's worker, which imports this file)
log = logging.getLogger("train")



@hydra.main(version_base="1.3", config_path="conf", config_name="train")
def main(cfg: DictConfig) -> float:
    """Returns the metric a sweeper optimises (``cfg.optimize_metric``, set per dataset)."""
    # the pipeline (torch, Lightning, mlflow) is imported here, when a job runs: ``--cfg job``, ``--help``
    # and a refused override answer without it
    from core.errors import user_errors_without_traceback
    from pipelines.config_checks import check_size

    with user_errors_without_traceback(log, f"experiment {cfg.get('name')}"):
        check_size(cfg)   # before the imports below (seconds)
    from pipelines.fold_loop import check_objective, objective, run_experiment
    from pipelines.quiet import quiet_logs
    from pipelines.run_context import RunContext
    from pipelines.trainer import set_torch_threads
    from pipelines.trial import trial_pruning

    quiet_logs()
    with user_errors_without_traceback(log, f"experiment {cfg.get('name')}"):
        set_torch_threads(cfg.get("torch_threads"))
        check_objective(str(cfg.optimize_metric))
        with trial_pruning(cfg) as reporter:   # a trial of an Optuna study (hydra/sweeper=optuna): per-epoch reports, pruning
            context = RunContext.detect(fit_callbacks=[reporter.callback] if reporter is not None else [])
            metrics = run_experiment(cfg, context)
        if context.rank > 0:   # a follower rank of a distributed launch: rank 0 tracks and reports
            return float("nan")
        value = objective(metrics, cfg.optimize_metric)
        log.info("%s: %s = %.4g; %d metrics in %s", cfg.name, cfg.optimize_metric, value, len(metrics), cfg.paths.metrics_file)
        log.debug("%s: %s", cfg.name, {k: round(v, 4) for k, v in metrics.items() if k.endswith(".mean") and "." not in k[:-5]})
        return value


if __name__ == "__main__":
    main()
