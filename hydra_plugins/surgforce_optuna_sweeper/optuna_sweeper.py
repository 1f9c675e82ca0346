"""A Hydra sweeper that runs an Optuna study, one train.py job per trial, through any Hydra launcher.

Why our own and not hydra-optuna-mlflow-sweeper 0.1.3 (installed; the official hydra-optuna-sweeper pins
optuna < 3): that plugin creates its study run only when ``trainer.logger.tracking_uri`` is set (our
tracking is ``tracking.uri`` and our trainer config is instantiated as is), has no pruning (a pruned job
would end the sweep as a failure and nothing records PRUNED), counts only COMPLETE trials when resuming and
leaves a killed run's RUNNING trials behind, and logs the best parameters as mlflow params, which a
resumed study with a new best cannot change (mlflow refuses). The options keep its names
(``hydra.sweeper.optuna_config.*``), so its users find them where they expect.

Per batch of ``hydra.launcher.n_jobs`` trials (1 for the basic launcher): ``study.ask`` -> the launcher
runs the jobs with the trial's parameters and identity (``pipelines.trial.TrialRef.overrides``) -> each
job's return value (train.py: the validation objective), ``optuna.TrialPruned`` or failure is told to the
study -> the study run's best so far is updated. The logic lives in ``pipelines.sweep``.
"""

from __future__ import annotations

import logging
from typing import Any

from hydra.core.plugins import Plugins
from hydra.plugins.sweeper import Sweeper
from hydra.types import HydraContext, TaskFunction
from omegaconf import DictConfig, OmegaConf

from core.errors import ConfigError

log = logging.getLogger(__name__)


class OptunaSweeper(Sweeper):
    """``optuna_config``: storage (URL; required, the study lives there), study_name, direction
    (minimize | maximize), n_trials (finished trials wanted in the study, resumed ones included),
    sampler and pruner (``_target_`` configs or null), params (search space, Hydra sweep syntax)."""

    def __init__(self, optuna_config: DictConfig) -> None:
        self.optuna_config = optuna_config
        self.config: DictConfig | None = None
        self.launcher: Any = None

    def setup(self, *, hydra_context: HydraContext, task_function: TaskFunction, config: DictConfig) -> None:
        self.config = config
        self.launcher = Plugins.instance().instantiate_launcher(hydra_context=hydra_context, task_function=task_function, config=config)

    def sweep(self, arguments: list[str]) -> Any:
        import optuna

        from pipelines import sweep as S
        from pipelines.tracking import Tracker, redact_credentials
        from pipelines.trial import TrialRef

        assert self.config is not None and self.launcher is not None
        oc, cfg = self.optuna_config, self.config
        for key in ("storage", "study_name"):
            if not oc.get(key):
                raise ConfigError(f"hydra.sweeper.optuna_config.{key} is required (conf/hydra/sweeper/optuna.yaml)")
        storage, name, direction, n_trials = S.absolute_storage(str(oc.storage)), str(oc.study_name), str(oc.direction), int(oc.n_trials)
        params = OmegaConf.to_container(oc.params, resolve=True) if oc.get("params") else {}
        space, fixed = S.search_space(params, arguments)  # type: ignore[arg-type]
        if not space:
            log.warning("no search space (hydra.sweeper.optuna_config.params is empty): every trial runs the same config")
        S.check_search_keys(cfg, space)
        exclude = list(OmegaConf.select(cfg, "hydra.job.config.override_dirname.exclude_keys", default=[]) or [])
        study = S.open_study(storage, name, direction, None, S.study_identity(space, fixed, direction, exclude))
        sampler = S.launch_sampler(oc.get("sampler"), study)
        if sampler is not None:
            study.sampler = sampler
        remaining = max(0, n_trials - S.finished(study))
        S.requeue_interrupted(study, remaining)
        tracker = Tracker(cfg.tracking.uri, cfg.tracking.experiment, cfg.tracking.get("artifact_location"))
        study_run, resumed = tracker.study_run(name, storage, {"surgforce.experiment": str(cfg.name), "surgforce.family": str(cfg.dataset.family)})
        # trials at once: optuna_config.n_jobs (set it for Ray / Slurm), else the launcher's n_jobs (joblib), else 1
        n_jobs = max(1, int(oc.get("n_jobs") or OmegaConf.select(cfg, "hydra.launcher.n_jobs", default=1) or 1))
        status = "FAILED"
        try:
            S.log_study_settings(tracker, study_run, space, {
                "direction": direction, "optimize_metric": str(cfg.optimize_metric), "storage": storage,
                "sampler": OmegaConf.to_container(oc.sampler, resolve=True) if oc.get("sampler") else None,
                "pruner": OmegaConf.to_container(oc.pruner, resolve=True) if oc.get("pruner") else None,
                "fixed_overrides": fixed,
            })
            log.info("optuna study '%s' (%s)%s: %d finished, %d to run; mlflow study run %s", name, redact_credentials(storage),
                     " resumed" if resumed else "", S.finished(study), remaining, study_run)
            while remaining > 0:
                trials = [S.ask_new(study, space) for _ in range(min(n_jobs, remaining))]
                batch = [S.trial_overrides(t, fixed, TrialRef(storage, name, t.number, study_run)) for t in trials]
                returns = self.launcher.launch(batch, initial_job_idx=trials[0].number)
                failure: BaseException | None = None
                for trial, ret in zip(trials, returns, strict=True):
                    try:   # every trial of the batch is told before a failure stops the sweep
                        state = S.tell(study, trial, ret)
                    except BaseException as exc:
                        failure = failure or exc
                        log.error("trial %d: FAIL (%s)", trial.number, type(exc).__name__)
                        continue
                    if state == optuna.trial.TrialState.COMPLETE:
                        tracker.log_metrics(study_run, {"trial_value": float(ret.return_value)}, step=trial.number)
                    log.info("trial %d: %s", trial.number, state.name)
                if failure is not None:
                    raise failure
                remaining -= len(trials)
                S.log_study_progress(tracker, study_run, study, n_trials)
            best = S.log_study_progress(tracker, study_run, study, n_trials)
            same = S.constant_objective(study)
            if same is not None:
                log.warning("every completed trial of study '%s' returned %s = %g: the objective does not tell the trials apart "
                            "(a validation split without the class the metric needs, e.g. at size=smoke?); the best trial is arbitrary",
                            name, cfg.optimize_metric, same)
            status = "FINISHED"
            log.info("best trial: %s", best)
            return best
        finally:
            if status == "FINISHED":
                tracker.complete(study_run)
            else:
                tracker.fail(study_run)
