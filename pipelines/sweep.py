"""The sweeper side of an Optuna study (used by ``hydra_plugins/surgforce_optuna_sweeper``): the search
space from Hydra sweep syntax, the study in its storage (resumed, with a check that it is the same
search), the trials an interrupted run left behind, what a finished job tells the study, and the
study's mlflow run (``surgforce.kind = study``) with the best parameters. The job side (a trial
reporting and pruning) is ``pipelines.trial``.

Search space syntax (``hydra.sweeper.optuna_config.params`` or sweep overrides on the command line,
which win): ``interval(a, b)`` (float; ``tag(log, interval(a, b))`` log-uniform; ``tag(int, ...)``
integers), ``choice(x, y, ...)`` and ``range(a, b[, step])`` (categorical).
"""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import optuna
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.core.override_parser.types import IntervalSweep, Override, Transformer
from omegaconf import DictConfig, OmegaConf
from optuna.distributions import BaseDistribution, CategoricalDistribution, FloatDistribution, IntDistribution, distribution_to_json
from optuna.trial import FrozenTrial, TrialState

from core.errors import ConfigError
from pipelines.tracking import Tracker
from pipelines.trial import TRIAL_TAG, TrialRef

log = logging.getLogger(__name__)

IDENTITY_ATTR = "surgforce.identity"   # study user attribute: the search it was created for (search space, fixed overrides, direction)
RETRY_ATTR = "surgforce.retry_of"      # trial user attribute: the interrupted trial whose parameters it runs again
FINISHED = (TrialState.COMPLETE, TrialState.PRUNED)   # the trials that count towards n_trials
DUPLICATE_ATTR = "surgforce.duplicate_of"   # trial user attribute: the finished trial whose parameters the sampler proposed again
MAX_REDRAWS = 100
_MISSING = object()


def distribution(override: Override) -> BaseDistribution:
    """The Optuna distribution of one Hydra sweep override (interval, choice, range)."""
    if override.is_choice_sweep() or override.is_range_sweep():
        return CategoricalDistribution(list(override.sweep_iterator(transformer=Transformer.encode)))
    if override.is_interval_sweep():
        value = override.value()
        assert isinstance(value, IntervalSweep)
        is_log = "log" in value.tags
        if "int" in value.tags:
            return IntDistribution(int(value.start), int(value.end), log=is_log)
        return FloatDistribution(float(value.start), float(value.end), log=is_log)
    raise ConfigError(f"search space: '{override.input_line}' is not interval(...), choice(...) or range(...)")


def search_space(params: Mapping[str, Any], arguments: Sequence[str]) -> tuple[dict[str, BaseDistribution], list[str]]:
    """(search space {key: distribution}, the fixed overrides every trial gets) from the sweeper's
    ``params`` and the command line's overrides (a sweep override there replaces the same key's
    ``params`` entry; any other override is fixed)."""
    parser = OverridesParser.create()
    space: dict[str, BaseDistribution] = {}
    for o in parser.parse_overrides([f"{k}={v}" for k, v in (params or {}).items()]):
        if not o.is_sweep_override():
            raise ConfigError(f"hydra.sweeper.optuna_config.params.{o.get_key_element()}: '{o.input_line}' is a fixed value, "
                             "not interval(...), choice(...) or range(...); set it as a plain override instead")
        space[o.get_key_element()] = distribution(o)
    fixed: list[str] = []
    for o in parser.parse_overrides(list(arguments)):
        if o.is_sweep_override():
            space[o.get_key_element()] = distribution(o)
        else:
            fixed.append(str(o.input_line))
    return space, fixed


def check_search_keys(cfg: DictConfig, space: Mapping[str, BaseDistribution]) -> None:
    """Refuse, before any trial runs, a searched key that the composed config does not have (a
    search space written for another model); a config group (``model=...``) or ``+key`` is left to Hydra."""
    groups = set(OmegaConf.select(cfg, "hydra.runtime.choices", default={}) or {})
    bad = [k for k in space if not k.startswith(("+", "~")) and k not in groups
           and OmegaConf.select(cfg, k.lstrip("+"), default=_MISSING, throw_on_missing=False) is _MISSING]
    if bad:
        raise ConfigError(f"hydra.sweeper.optuna_config.params: {', '.join(bad)} not in the config of this run "
                         f"(model {OmegaConf.select(cfg, 'model.name', default='?')}); conf/hparams_search/<family>.yaml "
                         "says which experiment its search space is for")


def study_identity(space: Mapping[str, BaseDistribution], fixed: Sequence[str], direction: str, exclude: Sequence[str] = ()) -> dict[str, Any]:
    """What makes two runs the same study: the search space, the fixed overrides (without the keys
    ``exclude`` names: the ones that do not change a job's computation) and the direction."""
    keys = set(exclude)
    parser = OverridesParser.create()
    kept = sorted(o.input_line for o in parser.parse_overrides(list(fixed)) if o.key_or_group not in keys)
    return {"search_space": {k: json.loads(distribution_to_json(d)) for k, d in sorted(space.items())},
            "fixed_overrides": kept, "direction": direction}


def absolute_storage(storage: str) -> str:
    """A relative ``sqlite:///`` path made absolute (against this, the launching, process's working
    directory), so jobs that run elsewhere (Ray workers, Slurm nodes) open the same file; other URLs
    as given (a distributed sweep shares a database server: ``postgresql+psycopg2://...``)."""
    prefix = "sqlite:///"
    if storage.startswith(prefix) and not storage[len(prefix):].startswith("/"):
        return prefix + str(Path(storage[len(prefix):]).resolve())
    return storage


def open_study(storage: str, name: str, direction: str, sampler: optuna.samplers.BaseSampler | None,
               identity: Mapping[str, Any]) -> optuna.Study:
    """The study ``name`` in ``storage`` (created, or loaded to resume); a stored study of another search
    (``identity`` differs) is an error that says what differs. A ``sqlite:///`` file's folder is created."""
    if direction not in ("minimize", "maximize"):
        raise ConfigError(f"hydra.sweeper.optuna_config.direction: '{direction}' (minimize | maximize)")
    if storage.startswith("sqlite:///"):
        Path(storage[len("sqlite:///"):]).parent.mkdir(parents=True, exist_ok=True)
    study = optuna.create_study(storage=storage, study_name=name, direction=direction, sampler=sampler, load_if_exists=True)
    stored = study.user_attrs.get(IDENTITY_ATTR)
    ident = json.loads(json.dumps(identity))
    if stored is None:
        study.set_user_attr(IDENTITY_ATTR, ident)
    elif stored != ident:
        diff = sorted(k for k in ident if stored.get(k) != ident[k])
        raise ConfigError(f"optuna study '{name}' in {storage} was created for another search ({', '.join(diff)} differ: "
                         f"stored {({k: stored.get(k) for k in diff})}, now {({k: ident[k] for k in diff})}); "
                         "give hydra.sweeper.optuna_config.study_name a new name or delete the study")
    return study


def launch_sampler(sampler_cfg: Any, study: optuna.Study) -> optuna.samplers.BaseSampler | None:
    """The sampler of this launch from its config (``_target_`` and arguments; None: Optuna's default).
    A seeded sampler is re-seeded from (its seed, the trials already in the study): every launch seeded
    alike would replay the first launch's random start-up draws when a study is resumed."""
    from hydra.utils import instantiate

    from datasets.seeding import named_seed

    if sampler_cfg is None:
        return None
    conf = OmegaConf.to_container(sampler_cfg, resolve=True) if OmegaConf.is_config(sampler_cfg) else dict(sampler_cfg)
    if conf.get("seed") is not None and len(study.trials):
        conf["seed"] = named_seed(int(conf["seed"]), f"launch-after-{len(study.trials)}")
    return instantiate(conf)


def ask_new(study: optuna.Study, space: Mapping[str, BaseDistribution]) -> optuna.Trial:
    """``study.ask(space)``, never repeating a finished or running trial's parameters: a proposal equal to a
    COMPLETE, PRUNED or RUNNING trial's (whatever the sampler) is marked FAIL with ``DUPLICATE_ATTR`` (it does not
    count towards n_trials) and drawn again; a re-queued interrupted trial (``RETRY_ATTR``) is kept."""
    # finished trials, and those running now (asked earlier in this batch of parallel jobs)
    done = {json.dumps(t.params, sort_keys=True, default=str): t.number
            for t in study.get_trials(deepcopy=False, states=(*FINISHED, TrialState.RUNNING))}
    for _ in range(MAX_REDRAWS):
        trial = study.ask(space)
        key = json.dumps(trial.params, sort_keys=True, default=str)
        if RETRY_ATTR in trial.user_attrs or key not in done or not space:
            return trial
        trial.set_user_attr(DUPLICATE_ATTR, done[key])
        study.tell(trial, state=TrialState.FAIL)
        log.info("trial %d repeated finished trial %d's parameters: drawn again", trial.number, done[key])
    raise RuntimeError(f"the sampler proposed finished trials' parameters {MAX_REDRAWS} times in a row: "
                       "the search space is exhausted (every combination was tried); stop the study or widen the space")


def constant_objective(study: optuna.Study) -> float | None:
    """The one value every completed trial returned, when there are at least two and they are all
    equal (an objective that cannot tell the trials apart, e.g. a validation split without the class
    its metric needs); else None."""
    values = {float(t.value) for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)) if t.value is not None}
    n = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)))
    return values.pop() if n >= 2 and len(values) == 1 else None


def finished(study: optuna.Study) -> int:
    """Trials that count towards ``n_trials``: completed and pruned ones (a failed trial runs again)."""
    return len(study.get_trials(deepcopy=False, states=FINISHED))


def requeue_interrupted(study: optuna.Study, limit: int) -> list[int]:
    """Trials left RUNNING by a killed sweep are marked FAIL, and (up to ``limit``) their parameters are
    queued so the next trials run them again. Assumes no other sweeper runs this study right now.
    Returns the numbers of the interrupted trials."""
    stale = study.get_trials(deepcopy=False, states=(TrialState.RUNNING,))
    for i, t in enumerate(stale):
        study.tell(t.number, state=TrialState.FAIL)
        if i < limit:
            study.enqueue_trial(dict(t.params), user_attrs={RETRY_ATTR: t.number})
    if stale:
        log.warning("trials %s were interrupted: marked FAIL, their parameters run again", [t.number for t in stale])
    return [t.number for t in stale]


def trial_overrides(trial: optuna.Trial, fixed: Sequence[str], ref: TrialRef) -> tuple[str, ...]:
    """A trial job's overrides: its parameters, the fixed overrides and the trial's identity."""
    return tuple(f"{k}={v}" for k, v in trial.params.items()) + tuple(fixed) + ref.overrides()


def tell(study: optuna.Study, trial: optuna.Trial, job_return: Any) -> TrialState:
    """Tell the study how a trial's job ended: its value; PRUNED when it raised ``optuna.TrialPruned``;
    FAIL for a non-finite value (the study goes on) or another exception (re-raised: the sweep stops)."""
    try:
        value = job_return.return_value
    except optuna.TrialPruned:
        study.tell(trial, state=TrialState.PRUNED)
        return TrialState.PRUNED
    except BaseException:
        study.tell(trial, state=TrialState.FAIL)
        raise
    if value is None or not math.isfinite(float(value)):
        log.warning("trial %d returned %r: marked FAIL", trial.number, value)
        study.tell(trial, state=TrialState.FAIL)
        return TrialState.FAIL
    study.tell(trial, float(value))
    return TrialState.COMPLETE


def best_trial(study: optuna.Study) -> FrozenTrial | None:
    try:
        return study.best_trial
    except ValueError:   # no completed trial
        return None


def log_study_settings(tracker: Tracker, run_id: str, space: Mapping[str, BaseDistribution], settings: Mapping[str, Any]) -> None:
    """The study run's params: the search space (``search.<key>``, the distribution as JSON) and the
    fixed settings (``settings``: direction, storage, sampler, pruner...)."""
    params = {f"search.{k}": distribution_to_json(d) for k, d in space.items()}
    params.update({str(k): v for k, v in settings.items()})
    tracker.log_params(run_id, params)


def log_study_progress(tracker: Tracker, run_id: str, study: optuna.Study, n_trials: int) -> dict[str, Any] | None:
    """Counts of trials (``n_complete`` / ``n_pruned`` / ``n_fail``) and the best trial so far on the study
    run: metric ``best_value``, tags ``best.<param>`` (a resumed study's best may change; mlflow params
    cannot), ``best_trial``, ``best_run_id`` (the best trial's parent run) and the artifact best_params.json.
    Returns the best trial's summary (None without a completed trial)."""
    trials = study.get_trials(deepcopy=False)
    counts = {s.name.lower(): sum(t.state == s for t in trials) for s in (TrialState.COMPLETE, TrialState.PRUNED, TrialState.FAIL)}
    tracker.log_metrics(run_id, {f"n_{k}": float(v) for k, v in counts.items()}, step=len(trials))
    tags = {"n_trials": str(n_trials)}
    best = best_trial(study)
    summary = None
    if best is not None:
        runs = [r for r in tracker.child_runs(run_id) if r.data.tags.get(TRIAL_TAG) == str(best.number)]
        best_run = max(runs, key=lambda r: r.info.start_time).info.run_id if runs else ""
        tracker.log_metrics(run_id, {"best_value": float(best.value)}, step=len(trials))
        tags.update({f"best.{k}": str(v) for k, v in best.params.items()})
        tags.update({"best_trial": str(best.number), "best_run_id": best_run})
        summary = {"trial": best.number, "value": best.value, "params": best.params, "run_id": best_run}
        tracker.log_dict(run_id, summary, "best_params.json")
    tracker.set_tags(run_id, tags)
    return summary
