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
