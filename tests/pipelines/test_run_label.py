"""Sweep jobs' mlflow run names read as their values (issue 23, item 12): the swept values first,
no Hydra ``+`` / ``=`` syntax; the files keep ``paths.run_key``."""

from __future__ import annotations

from pipelines.job_key import job_key, run_label, split_overrides


def test_an_optuna_trial_is_named_by_its_number_and_values():
    key = job_key("scleral_lstm_h500", "+optuna.trial=3,model.lr=0.001,model.net_kwargs.hidden_size=64")
    assert run_label(key) == "trial 3: lr 0.001, hidden_size 64 | scleral_lstm_h500"


def test_a_multirun_job_drops_the_experiment_override_and_keeps_ambiguous_keys_whole():
    assert run_label("x/experiment=x,model.lr=1e-3,size=smoke") == "lr 1e-3, size smoke | x"
    assert run_label("x/model.lr=1,backbone.lr=2,model.inputs=[video,imu]") == "model.lr 1, backbone.lr 2, inputs [video,imu] | x"


def test_a_single_run_is_its_experiment_name():
    assert run_label(job_key("scleral_lstm_h500", "")) == "scleral_lstm_h500"


def test_commas_inside_brackets_and_quotes_belong_to_the_value():
    assert split_overrides("a=[1,2],b='x,y',+c={k:1,j:2}") == ["a=[1,2]", "b='x,y'", "+c={k:1,j:2}"]


def test_a_basic_multirun_keys_a_job_by_what_it_sweeps():
    """``-m experiment=a,b size=default``: the jobs' files are those of single runs (the shared size is
    left out, the experiment is the name); a swept value other than the experiment stays in the key."""
    from pipelines.job_key import swept_part

    argv = ["-m", "experiment=a,b", "size=default", "trainer.enable_progress_bar=false"]
    assert swept_part("experiment=a,size=default", argv) == ""
    assert job_key("a", swept_part("experiment=a,size=default", argv) or "") == "a"
    sweep = ["--multirun", "experiment=a", "model.lr=1e-3,1e-4", "size=smoke"]
    assert swept_part("experiment=a,model.lr=1e-3,size=smoke", sweep) == "model.lr=1e-3"
    assert swept_part("experiment=a,size=smoke", ["-m", "experiment=a", "size=smoke"]) == ""   # one job: a single run's files
    assert swept_part("model.lr=0.1", ["resume=true,false", "model.lr=0.1"]) is None   # only an excluded key swept: the dirname
    assert swept_part("x=1", ["bad=[unclosed"]) is None
