"""Distributed launchers and multi-node DDP configs: a 2-job sweep through the Ray launcher on a
local Ray cluster (loopback) and through submitit's local executor; the Slurm launcher and the
torchrun / Slurm DDP trainer configs composed and checked against what Lightning and submitit read."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from hydra.utils import instantiate
from lightning.fabric.utilities.rank_zero import rank_zero_only
from lightning.pytorch.plugins.environments import SLURMEnvironment, TorchElasticEnvironment
from mlflow.tracking import MlflowClient
from omegaconf import OmegaConf

from ops.tracking_server import free_port
from tests.conftest import ROOT, compose_cfg
from tests.server_fixtures import ray_cluster  # noqa: F401  (fixture)

SWEEP = ["model=scleral/threshold,scleral/kalman", "size=smoke", "trainer.enable_progress_bar=false"]


def sweep(tmp: Path, launcher_args: list[str], env: dict[str, str] | None = None, timeout: int = 600) -> None:
    cmd = [sys.executable, "train.py", "-m", *launcher_args, *SWEEP, f"paths.root={tmp}", f"tracking.uri=sqlite:///{tmp}/mlflow.db",
           f"hydra.sweep.dir={tmp}/multirun"]
    full_env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1", **(env or {}))
    proc = subprocess.run(cmd, cwd=ROOT, env=full_env, capture_output=True, text=True, timeout=timeout)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]


def check_two_jobs(tmp: Path) -> None:
    """Both jobs of the sweep: a completed, finished parent run each with finished fold runs, and
    each job's own metrics file holding the parent's aggregate."""
    client = MlflowClient(f"sqlite:///{tmp}/mlflow.db")
    exp = client.get_experiment_by_name("surgforce-scleral")
    parents = client.search_runs([exp.experiment_id], "tags.`surgforce.kind` = 'parent' and tags.`surgforce.complete` = '1'")
    assert sorted(p.data.tags["surgforce.experiment"] for p in parents) == ["scleral_kalman_h500", "scleral_threshold_h500"]
    for p in parents:
        key = p.data.tags["surgforce.run_key"]
        assert p.info.status == "FINISHED" and key.startswith(p.data.tags["surgforce.experiment"] + "/"), key
        folds = client.search_runs([exp.experiment_id], f"tags.`mlflow.parentRunId` = '{p.info.run_id}'")
        assert folds and all(f.info.status == "FINISHED" for f in folds), key
        local = json.loads((tmp / "reports" / "metrics" / "scleral" / f"{key}.json").read_text())
        assert p.data.metrics["beta.mean"] == pytest.approx(local["beta.mean"], abs=1e-6), key
        assert (tmp / "reports" / "scleral" / key / "folds_table.md").exists(), key


@pytest.mark.slow
def test_ray_launcher_two_job_sweep_on_a_local_cluster(ray_cluster, tmp_path):  # noqa: F811
    sweep(tmp_path, ["hydra/launcher=ray_cluster"], env=ray_cluster.env())
    check_two_jobs(tmp_path)


@pytest.mark.slow
def test_submitit_local_two_job_sweep(tmp_path):
    sweep(tmp_path, ["hydra/launcher=submitit_local", "hydra.launcher.timeout_min=10"])
    check_two_jobs(tmp_path)
    # the jobs ran through submitit: one result pickle per job in its folder
    assert len(list((tmp_path / "multirun" / ".submitit").glob("*/*_result.pkl"))) == 2


def hydra_launcher(overrides: list[str]):
    return compose_cfg_with_hydra(overrides).hydra.launcher


def compose_cfg_with_hydra(overrides: list[str]):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="train", overrides=overrides, return_hydra_config=True)


def test_slurm_launcher_config():
    launcher = hydra_launcher(["hydra/launcher=slurm", "hydra.launcher.partition=gpu", "hydra.launcher.gpus_per_node=4"])
    assert launcher._target_ == "hydra_plugins.hydra_submitit_launcher.submitit_launcher.SlurmLauncher"
    assert launcher.partition == "gpu" and launcher.gpus_per_node == 4
    assert {"timeout_min", "cpus_per_task", "mem_gb", "nodes", "tasks_per_node", "setup"} <= set(launcher)


def test_ray_launcher_config_reads_the_cluster_address(monkeypatch):
    monkeypatch.setenv("RAY_ADDRESS", "10.0.0.7:6379")
    launcher = hydra_launcher(["hydra/launcher=ray_cluster"])
    assert launcher._target_ == "hydra_plugins.hydra_ray_launcher.ray_launcher.RayLauncher"
    assert OmegaConf.to_container(launcher.ray.init, resolve=True) == {"address": "10.0.0.7:6379", "object_store_memory": None}
    monkeypatch.delenv("RAY_ADDRESS")
    assert hydra_launcher(["hydra/launcher=ray_cluster"]).ray.init.address == "auto"


# environments of one rank as torchrun / srun set them (2 nodes x 2 processes; this is rank 3)
TORCHRUN_ENV = {"TORCHELASTIC_RUN_ID": "t1", "RANK": "3", "LOCAL_RANK": "1", "GROUP_RANK": "1", "WORLD_SIZE": "4",
                "LOCAL_WORLD_SIZE": "2", "GROUP_WORLD_SIZE": "2", "MASTER_ADDR": "127.0.0.1", "MASTER_PORT": "29500"}
SLURM_ENV = {"SLURM_NTASKS": "4", "SLURM_NTASKS_PER_NODE": "2", "SLURM_NNODES": "2", "SLURM_JOB_NAME": "train", "SLURM_PROCID": "3",
             "SLURM_LOCALID": "1", "SLURM_NODEID": "1", "SLURM_NODELIST": "node[1-2]", "SLURM_JOB_ID": "42"}


def clear_launcher_env(monkeypatch) -> None:
    for k in [*TORCHRUN_ENV, *SLURM_ENV, "SLURM_JOB_NUM_NODES"]:
        monkeypatch.delenv(k, raising=False)


@pytest.mark.parametrize(("trainer", "env", "environment"), [("ddp_torchrun", TORCHRUN_ENV, TorchElasticEnvironment),
                                                           ("ddp_slurm", SLURM_ENV, SLURMEnvironment)])
def test_multi_node_ddp_configs_match_the_cluster_environment(monkeypatch, trainer, env, environment):
    """The trainer config read inside one rank: Lightning picks the cluster environment, and the
    shape (nodes x devices) agrees with the launcher's, which Lightning checks."""
    clear_launcher_env(monkeypatch)
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    # building the Trainer sets Lightning's process-wide rank (to 3 here): restored after the test, so
    # rank-zero-only logging in the tests that run after it in this process is not switched off
    monkeypatch.setattr(rank_zero_only, "rank", rank_zero_only.rank)
    cfg = compose_cfg("train", [f"trainer={trainer}", "trainer.accelerator=cpu"])
    assert (cfg.trainer.num_nodes, cfg.trainer.devices, cfg.trainer.strategy) == (2, 2, "ddp")
    tr = instantiate(cfg.trainer, logger=False, enable_checkpointing=False)
    assert isinstance(tr.strategy.cluster_environment, environment)
    assert (tr.num_nodes, tr.num_devices, tr.world_size, tr.global_rank, tr.local_rank, tr.node_rank) == (2, 2, 4, 3, 1, 1)


def test_ddp_configs_outside_a_cluster_default_to_one_process(monkeypatch):
    clear_launcher_env(monkeypatch)
    for trainer in ("ddp_torchrun", "ddp_slurm"):
        cfg = compose_cfg("train", [f"trainer={trainer}"])
        assert (cfg.trainer.num_nodes, cfg.trainer.devices) == (1, 1), trainer


@pytest.mark.slow
def test_torchrun_two_processes_on_loopback_track_one_experiment(tmp_path):
    """``torchrun --nproc_per_node=2 train.py trainer=ddp_torchrun``: both ranks train the fold
    together (gloo on CPU) and the experiment is one parent run with one run per fold (rank 1
    follows rank 0's plan, tracks nothing and writes no reports of the experiment)."""
    port = free_port()
    cmd = [str(Path(sys.executable).with_name("torchrun")), "--nnodes=1", "--nproc_per_node=2", "--master_addr=127.0.0.1", f"--master_port={port}",
           "train.py", "trainer=ddp_torchrun", "experiment=scleral_lstm_h500", "size=smoke", "trainer.max_epochs=1",
           "trainer.enable_progress_bar=false", f"paths.root={tmp_path}", f"tracking.uri=sqlite:///{tmp_path}/mlflow.db",
           f"hydra.run.dir={tmp_path}/out"]
    # SURGFORCE_VERBOSE=1: Lightning's banner (quieted for users) says how many processes DDP started
    proc = subprocess.run(cmd, cwd=ROOT, env=dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1", SURGFORCE_VERBOSE="1"),
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "Starting with 2 processes" in proc.stdout + proc.stderr          # Lightning ran DDP over torchrun's two ranks
    client = MlflowClient(f"sqlite:///{tmp_path}/mlflow.db")
    exp = client.get_experiment_by_name("surgforce-scleral")
    runs = client.search_runs([exp.experiment_id])
    kinds = sorted(r.data.tags.get("surgforce.kind", "") for r in runs)
    assert kinds == ["fold", "parent"], kinds
    assert (tmp_path / "checkpoints" / "scleral" / "scleral_lstm_h500" / "holdout" / "best.ckpt").exists()


def test_launch_plan_is_read_only_by_its_own_launch(tmp_path, monkeypatch):
    """Rank 0's plan file carries its launch's id (a new one it hands to the children Lightning's
    launcher starts, or Slurm's job / step / restart): a follower of that launch reads it, a
    follower of a later launch (a rerun, a requeued job) waits for its own and never acts on it."""
    from pipelines import launch_ranks

    for k in (launch_ranks.LAUNCH_ENV, "SLURM_JOB_ID", "SLURM_NTASKS", "SLURM_STEP_ID", "SLURM_RESTART_COUNT", *launch_ranks.TORCHRUN_ENV):
        monkeypatch.delenv(k, raising=False)
    monkeypatch.setenv(launch_ranks.LAUNCH_ENV, "")    # unset, and restored after the test (write_plan sets it)
    plan = {"parent": "abc", "resumed": False, "done": ["fold0"]}
    assert launch_ranks.share_plan(tmp_path, plan) == plan
    key = launch_ranks.launch_id()
    assert key and json.loads((tmp_path / launch_ranks.PLAN_FILE).read_text())["launch"] == key
    assert launch_ranks.share_plan(tmp_path, None)["done"] == ["fold0"]          # a child with the inherited id
    monkeypatch.setenv(launch_ranks.LAUNCH_ENV, "a-later-launch")
    with pytest.raises(TimeoutError, match="a-later-launch"):
        launch_ranks.wait_for_plan(tmp_path, timeout_s=0.3, poll_s=0.05)
    monkeypatch.delenv(launch_ranks.LAUNCH_ENV)
    monkeypatch.setenv("SLURM_JOB_ID", "42")
    monkeypatch.setenv("SLURM_NTASKS", "4")
    monkeypatch.setenv("SLURM_STEP_ID", "0")
    first = launch_ranks.launch_id()
    monkeypatch.setenv("SLURM_RESTART_COUNT", "1")
    assert launch_ranks.launch_id() != first                                        # a requeued job is a new launch
