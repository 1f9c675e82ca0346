"""Optuna sweeps (hydra/sweeper=optuna, hydra_plugins/surgforce_optuna_sweeper): a study run with its trials'
parent runs nested under it and the best parameters, resumed after a kill from its storage, hopeless trials
pruned from the per-epoch validation loss; plus the pieces on their own (search space, study identity,
interrupted trials, the reporting sign) and every family's search space against its experiment's config."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import optuna
import pytest
from hydra import compose, initialize_config_dir
from mlflow.tracking import MlflowClient
from optuna.distributions import CategoricalDistribution, FloatDistribution, IntDistribution
from optuna.trial import TrialState

from pipelines import sweep as S
from pipelines.trial import EpochReporter, pruned_reason
from tests.conftest import ROOT

LSTM = ["experiment=scleral_lstm_h500", "trainer.max_epochs=2", "size=smoke", "trainer.enable_progress_bar=false"]


def train(args, tmp, timeout=600):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    cmd = [sys.executable, "train.py", *args, f"paths.root={tmp}", f"tracking.uri=sqlite:///{tmp}/mlflow.db",
           f"hydra.sweep.dir={tmp}/multirun"]
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    return proc


def runs_of(tmp, kind):
    client = MlflowClient(f"sqlite:///{tmp}/mlflow.db")
    exp = client.get_experiment_by_name("surgforce-scleral")
    return client, client.search_runs([exp.experiment_id], f"tags.`surgforce.kind` = '{kind}'", max_results=1000)


# -- the pieces ---------------------------------------------------------------------------------------------------
def test_search_space_from_params_and_command_line():
    space, fixed = S.search_space({"model.lr": "tag(log, interval(1e-4, 1e-2))", "model.h": "choice(32, 64)"},
                                  ["model.h=range(1,4)", "model.k=tag(int, interval(2, 9))", "size=smoke"])
    assert space["model.lr"] == FloatDistribution(1e-4, 1e-2, log=True)
    assert space["model.h"] == CategoricalDistribution([1, 2, 3])      # the command line wins
    assert space["model.k"] == IntDistribution(2, 9)
    assert fixed == ["size=smoke"]
    with pytest.raises(ValueError, match="model.lr.*fixed value"):
        S.search_space({"model.lr": "0.1"}, [])


def test_a_stored_study_of_another_search_is_refused_and_interrupted_trials_run_again(tmp_path):
    url = f"sqlite:///{tmp_path}/optuna/s.db"
    space = {"x": FloatDistribution(0.0, 1.0)}
    ident = S.study_identity(space, ["size=smoke", "paths.root=/a"], "minimize", exclude=["paths.root"])
    assert ident["fixed_overrides"] == ["size=smoke"]
    study = S.open_study(url, "s", "minimize", None, ident)
    done = study.ask(space)
    study.tell(done, 0.5)
    killed = study.ask(space)   # what a killed sweep leaves: a RUNNING trial
    # the same search with a volatile override changed is the same study; another search is not
    again = S.open_study(url, "s", "minimize", None, S.study_identity(space, ["size=smoke", "paths.root=/b"], "minimize", ["paths.root"]))
    with pytest.raises(ValueError, match="another search.*fixed_overrides"):
        S.open_study(url, "s", "minimize", None, S.study_identity(space, ["size=default"], "minimize"))
    assert S.requeue_interrupted(again, limit=5) == [killed.number]
    assert again.trials[killed.number].state == TrialState.FAIL
    retry = again.ask(space)
    assert retry.params == killed.params and retry.user_attrs[S.RETRY_ATTR] == killed.number
    assert S.finished(again) == 1


@pytest.mark.slow
def test_a_resumed_study_never_repeats_a_finished_trials_parameters(tmp_path):
    """Three launches of one study with the same seeded random sampler config (what a chunked sweep
    does: n_trials=4, then 6, then 8): without re-seeding, launch 2's first draws are launch 1's. With
    ``launch_sampler`` + ``ask_new`` every finished trial's parameters are distinct; a sampler that can
    only repeat (a one-point space already tried) is refused with a message."""
    url = f"sqlite:///{tmp_path}/optuna/r.db"
    space = {"x": FloatDistribution(0.0, 1.0), "k": CategoricalDistribution([1, 2, 3])}
    sampler = {"_target_": "optuna.samplers.RandomSampler", "seed": 7}
    ident = S.study_identity(space, [], "minimize")

    def launch(n: int) -> None:
        study = S.open_study(url, "r", "minimize", None, ident)
        study.sampler = S.launch_sampler(sampler, study)
        while S.finished(study) < n:
            t = S.ask_new(study, space)
            study.tell(t, t.params["x"])

    for n in (4, 6, 8):
        launch(n)
    study = optuna.load_study(study_name="r", storage=url)
    params = [json.dumps(t.params, sort_keys=True) for t in study.get_trials(states=S.FINISHED)]
    assert len(params) == 8 and len(set(params)) == 8
    # the defect it fixes: the same seed every launch replays the first draws
    naive = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=7))
    again = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=7))
    assert naive.ask(space).params == again.ask(space).params
    # a proposal equal to a finished trial is marked FAIL and drawn again; an exhausted space is an error
    tiny = {"k": CategoricalDistribution([1])}
    one = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    first = S.ask_new(one, tiny)
    one.tell(first, 1.0)
    with pytest.raises(RuntimeError, match="search space is exhausted"):
        S.ask_new(one, tiny)
    fails = one.get_trials(states=(TrialState.FAIL,))
    assert fails and all(t.user_attrs[S.DUPLICATE_ATTR] == first.number for t in fails) and S.finished(one) == 1


def test_an_objective_equal_in_every_trial_is_recognised():
    study = optuna.create_study()
    for v in (0.0, 0.0, 0.0):
        study.enqueue_trial({"x": v})
    for _ in range(3):
        t = study.ask({"x": FloatDistribution(0.0, 1.0)})
        study.tell(t, 0.0)
    assert S.constant_objective(study) == 0.0
    t = study.ask({"x": FloatDistribution(0.0, 1.0)})
    study.tell(t, 0.5)
    assert S.constant_objective(study) is None and S.constant_objective(optuna.create_study()) is None


def test_reported_value_follows_the_study_direction_and_prunes():
    """A study that maximises gets -val_loss (a pruner reads 'worse' from the direction); one that minimises
    gets val_loss; the k-th fit reports at k * max_epochs + epoch; a ThresholdPruner prunes past its bound."""
    for direction, sign in (("maximize", -1.0), ("minimize", 1.0)):
        study = optuna.create_study(direction=direction, pruner=optuna.pruners.ThresholdPruner(upper=10.0, lower=-10.0))
        trial = study.ask()
        reporter = EpochReporter(trial, stride=5)
        assert reporter.callback("train_loss", "min") is None            # nothing to report without validation
        first, second = reporter.callback("val_loss", "min"), reporter.callback("val_loss", "min")
        trainer = SimpleNamespace(sanity_checking=False, current_epoch=1, is_global_zero=True, callback_metrics={"val_loss": 2.0},
                                  strategy=SimpleNamespace(broadcast=lambda v, src=0: v))
        first.on_validation_end(trainer, None)
        second.on_validation_end(trainer, None)
        trainer.sanity_checking = True
        first.on_validation_end(SimpleNamespace(**{**vars(trainer), "current_epoch": 3}), None)   # the sanity check is not reported
        frozen = study.trials[0]
        assert frozen.intermediate_values == {1: sign * 2.0, 6: sign * 2.0}
        trainer.sanity_checking, trainer.current_epoch, trainer.callback_metrics = False, 2, {"val_loss": 50.0}
        with pytest.raises(optuna.TrialPruned) as err:
            second.on_validation_end(trainer, None)
        assert "step 7" in pruned_reason(err.value)
    assert pruned_reason(RuntimeError("x")) is None


FAMILY_EXPERIMENTS = {   # each search space with the experiment its file names
    "scleral": ["experiment=scleral_lstm_h500"],
    "perforation": ["experiment=perforation_gru"],
    "perforation_svm": ["experiment=perforation_table1"],
    "palpation": ["experiment=base/palpation", "protocol=kfold_balanced"],
    "suture": ["experiment=suture_table1"],
    "endovascular": ["experiment=base/endovascular"],
}


@pytest.mark.parametrize("search", sorted(FAMILY_EXPERIMENTS))
def test_each_family_search_space_fits_its_experiment(search):
    """Every searched key exists in the experiment's config, the objective is a validation metric and the
    direction is the metric's better one (an error / RMSE is minimised, the rest maximised)."""
    with initialize_config_dir(version_base="1.3", config_dir=str(ROOT / "conf")):
        cfg = compose("train", overrides=[*FAMILY_EXPERIMENTS[search], f"hparams_search={search}"], return_hydra_config=True)
    oc = cfg.hydra.sweeper.optuna_config
    space, _ = S.search_space(dict(oc.params), [])
    assert len(space) >= 2
    S.check_search_keys(cfg, space)
    metric = str(cfg.optimize_metric)
    assert metric.startswith("val/"), metric
    assert oc.direction == ("minimize" if "rmse" in metric or "loss" in metric else "maximize")
    assert cfg.hydra.sweeper._target_.startswith("hydra_plugins.surgforce_optuna_sweeper.")
    with pytest.raises(ValueError, match="model.nope not in the config"):
        S.check_search_keys(cfg, {"model.nope": FloatDistribution(0, 1)})


# -- whole studies (train.py) -------------------------------------------------------------------------------------
@pytest.mark.slow
def test_study_of_four_trials_resumes_after_a_kill(tmp_path):
    """2 trials, then a trial left RUNNING (a killed sweep), then the study asked for 4: it runs only the
    missing trials (the interrupted one's parameters again), in the same study run; 4 trial parent runs nested
    under it (each with its fold run), the best parameters and value on it equal to the storage's."""
    search = [*LSTM, "hparams_search=scleral", "hydra.sweeper.optuna_config.pruner=null"]
    train([*search, "hydra.sweeper.optuna_config.n_trials=2"], tmp_path)
    url = f"sqlite:///{tmp_path}/optuna/scleral_lstm_h500.db"
    study = optuna.load_study(study_name="scleral_lstm_h500", storage=url)
    assert [t.state for t in study.trials] == [TrialState.COMPLETE] * 2
    killed = study.ask({k: d for k, d in study.trials[0].distributions.items()})
    train([*search, "hydra.sweeper.optuna_config.n_trials=4"], tmp_path)

    study = optuna.load_study(study_name="scleral_lstm_h500", storage=url)
    states = [t.state for t in study.trials]
    assert states.count(TrialState.COMPLETE) == 4 and states[killed.number] == TrialState.FAIL and len(states) == 5
    assert study.trials[3].params == killed.params and study.trials[3].user_attrs[S.RETRY_ATTR] == killed.number

    client, studies = runs_of(tmp_path, "study")
    assert len(studies) == 1
    srun = studies[0]
    assert srun.info.status == "FINISHED" and srun.data.tags["surgforce.study"] == "scleral_lstm_h500"
    assert {k[len("best."):]: v for k, v in srun.data.tags.items() if k.startswith("best.")} == {k: str(v) for k, v in study.best_params.items()}
    assert srun.data.metrics["best_value"] == pytest.approx(study.best_value)
    assert srun.data.tags["best_trial"] == str(study.best_trial.number)
    assert "search.model.lr" in srun.data.params and srun.data.params["direction"] == "maximize"

    _, parents = runs_of(tmp_path, "parent")
    trials = {int(r.data.tags["surgforce.trial"]): r for r in parents}
    assert sorted(trials) == [t.number for t in study.trials if t.state == TrialState.COMPLETE]
    assert srun.data.tags["best_run_id"] == trials[study.best_trial.number].info.run_id
    for number, run in trials.items():
        assert run.data.tags["mlflow.parentRunId"] == srun.info.run_id and run.info.status == "FINISHED"
        assert run.data.metrics["val/f1.mean"] == pytest.approx(study.trials[number].value)   # the objective: a validation value
        assert run.data.params["model.lr"] == str(study.trials[number].params["model.lr"])
        folds = client.search_runs([run.info.experiment_id], f"tags.`mlflow.parentRunId` = '{run.info.run_id}'")
        assert [f.data.tags["surgforce.fold"] for f in folds] == ["holdout"]
        assert (tmp_path / "checkpoints" / "scleral" / run.data.tags["surgforce.run_key"] / "holdout" / "best.ckpt").exists()
    assert len({r.data.tags["surgforce.run_key"] for r in trials.values()}) == 4   # each trial's files are its own


@pytest.mark.slow
def test_hopeless_trials_are_pruned_from_the_validation_loss(tmp_path):
    """The issue's form (-m hydra/sweeper=optuna, a search space on the command line) with a pruner that prunes
    at the first validation epoch: PRUNED in the storage, the trials' parent and fold runs KILLED and tagged."""
    train(["-m", "hydra/sweeper=optuna", *LSTM, "model.lr=tag(log,interval(1e-4,1e-2))", "hydra.sweeper.optuna_config.n_trials=2",
           "~hydra.sweeper.optuna_config.pruner", "+hydra.sweeper.optuna_config.pruner={_target_:optuna.pruners.ThresholdPruner,lower:0.0}"],
          tmp_path)
    study = optuna.load_study(study_name="scleral_lstm_h500", storage=f"sqlite:///{tmp_path}/optuna/scleral_lstm_h500.db")
    assert [t.state for t in study.trials] == [TrialState.PRUNED] * 2
    assert all(list(t.intermediate_values) == [0] and t.intermediate_values[0] < 0 for t in study.trials)   # -val_loss at epoch 0
    client, studies = runs_of(tmp_path, "study")
    assert len(studies) == 1 and studies[0].data.metrics["n_pruned"] == 2 and "best_trial" not in studies[0].data.tags
    _, parents = runs_of(tmp_path, "parent")
    assert len(parents) == 2
    for run in parents:
        assert run.info.status == "KILLED" and "pruned at step 0" in run.data.tags["surgforce.pruned"]
        assert run.data.tags["mlflow.parentRunId"] == studies[0].info.run_id
        (fold,) = client.search_runs([run.info.experiment_id], f"tags.`mlflow.parentRunId` = '{run.info.run_id}'")
        assert fold.info.status == "KILLED" and "surgforce.pruned" in fold.data.tags


@pytest.mark.slow
def test_storage_passwords_never_reach_mlflow(tmp_path):
    """A PostgreSQL storage URL (what a distributed study uses) is logged without its password: in
    the params of a trial's config, in tags and in logged dicts."""
    from pipelines.sweep import absolute_storage
    from pipelines.tracking import Tracker, redact_credentials

    url = "postgresql+psycopg2://optuna:s3cr#t@db.lab:5432/studies"
    assert redact_credentials(url) == "postgresql+psycopg2://optuna:***@db.lab:5432/studies"
    assert redact_credentials({"optuna": {"storage": url, "trial": 3}, "x": [url, "sqlite:///a.db"]}) == {
        "optuna": {"storage": "postgresql+psycopg2://optuna:***@db.lab:5432/studies", "trial": 3},
        "x": ["postgresql+psycopg2://optuna:***@db.lab:5432/studies", "sqlite:///a.db"]}
    tracker = Tracker(f"sqlite:///{tmp_path}/mlflow.db", "redact")
    run = tracker.client.create_run(tracker.experiment_id).info.run_id
    tracker.log_params(run, {"optuna": {"storage": url}})
    tracker.set_tags(run, {"storage": url})
    tracker.log_dict(run, {"storage": url}, "config.json")
    data = tracker.client.get_run(run).data
    logged = json.loads(Path(tracker.client.download_artifacts(run, "config.json", str(tmp_path))).read_text())
    for text in (data.params["optuna.storage"], data.tags["storage"], logged["storage"]):
        assert "s3cr#t" not in text and text.endswith(":***@db.lab:5432/studies")
    assert absolute_storage("sqlite:///./optuna/s.db") == f"sqlite:///{Path('optuna/s.db').resolve()}"
    assert absolute_storage(url) == url
