"""The training recipe of the task base: target standardisation (a model trained on 1000 y predicts
1000 times what a model trained on y predicts), decision cuts equal to a brute-force search over the
validation predictions, the convergence record of a planted fit cut short, and the tuned decision
written into the best checkpoint by the stage runner."""

from __future__ import annotations

import json
from pathlib import Path

import lightning as L
import numpy as np
import pytest
import torch
from omegaconf import OmegaConf
from sklearn.metrics import balanced_accuracy_score, f1_score

from models.decision_cut import best_balanced_cut, best_class_offsets, best_f1_cut
from models.palpation.module import PalpationModule
from models.scleral.warning_module import WarningModule
from pipelines.convergence import ConvergenceCallback, ConvergenceRecord, still_improving
from pipelines.run_context import RunContext
from pipelines.stages import Stage, _tune_decision, run_stages

# -- target standardisation ----------------------------------------------------------------------


class _SeqData(L.LightningDataModule):
    """IMU-only palpation batches: imu (B, T, 4), y (B, T, 1) = a smooth function of the IMU, mask."""

    def __init__(self, scale: float, n: int = 12, T: int = 20) -> None:
        super().__init__()
        g = torch.Generator().manual_seed(3)
        self.imu = torch.randn(n, T, 4, generator=g)
        y = 2.0 + torch.tanh(self.imu[..., :1] + 0.5 * self.imu[..., 1:2])
        self.y = (y * scale).float()
        self.ids = {"train": list(range(8)), "val": list(range(8, 12)), "test": list(range(8, 12))}

    def _items(self, idx):
        return [{"imu": self.imu[i], "y": self.y[i], "mask": torch.ones(self.imu.shape[1]), "modulus": torch.tensor(0.0)} for i in idx]

    def target_stats(self):
        y = self.y[self.ids["train"]].reshape(-1, 1).numpy()
        return y.mean(0), y.std(0)

    def train_dataloader(self):
        return torch.utils.data.DataLoader(self._items(self.ids["train"]), batch_size=4, shuffle=False)

    def val_dataloader(self):
        return torch.utils.data.DataLoader(self._items(self.ids["val"]), batch_size=4)


def _train_palpation(scale: float, tmp_path: Path, standardize: bool = True) -> torch.Tensor:
    L.seed_everything(0, workers=True, verbose=False)
    m = PalpationModule(video_dim=0, imu_dim=4, use_modulus=False, temporal="lstm", hidden=8, proj=8, n_out=1, dropout=0.0, lr=1e-2,
                        standardize_target=standardize)
    dm = _SeqData(scale)
    trainer = L.Trainer(accelerator="cpu", devices=1, max_steps=30, max_epochs=-1, logger=False, enable_progress_bar=False,
                        enable_model_summary=False, enable_checkpointing=False, deterministic=True, default_root_dir=str(tmp_path))
    trainer.fit(m, datamodule=dm)
    m.eval()
    with torch.no_grad():
        return m({"imu": dm.imu[8:], "mask": torch.ones(4, dm.imu.shape[1]), "modulus": torch.zeros(4)})


@pytest.mark.slow
def test_a_model_trained_on_1000_y_predicts_1000_times_the_model_trained_on_y(tmp_path):
    p1 = _train_palpation(1.0, tmp_path / "a")
    p1000 = _train_palpation(1000.0, tmp_path / "b")
    torch.testing.assert_close(p1000 / 1000.0, p1, rtol=1e-3, atol=1e-4)
    # without standardisation the same budget does not give the same model (the head must learn raw forces)
    raw1 = _train_palpation(1.0, tmp_path / "c", standardize=False)
    raw1000 = _train_palpation(1000.0, tmp_path / "d", standardize=False)
    assert not torch.allclose(raw1000 / 1000.0, raw1, rtol=1e-2, atol=1e-2)


def test_target_statistics_are_buffers_of_the_checkpoint_and_come_from_training_only(tmp_path):
    m = PalpationModule(video_dim=0, imu_dim=4, use_modulus=False, temporal="lstm", hidden=8, proj=8, n_out=1)
    assert {"target_mean", "target_std"} <= set(m.state_dict())
    dm = _SeqData(50.0)
    trainer = L.Trainer(accelerator="cpu", max_steps=1, logger=False, enable_progress_bar=False, enable_model_summary=False,
                        enable_checkpointing=False, default_root_dir=str(tmp_path))
    trainer.fit(m, datamodule=dm)
    y_train = dm.y[:8].reshape(-1).numpy()
    assert float(m.target_mean) == pytest.approx(y_train.mean(), rel=1e-5)
    assert float(m.target_std) == pytest.approx(y_train.std(), rel=1e-5)
    assert float(m.target_mean) != pytest.approx(dm.y.reshape(-1).numpy().mean(), rel=1e-6)   # not the validation recordings'


# -- decision cuts -------------------------------------------------------------------------------


def test_balanced_cut_equals_a_brute_force_search():
    rng = np.random.default_rng(0)
    y = rng.integers(0, 2, 300)
    s = rng.normal(size=300) + 1.2 * y
    cut, score = best_balanced_cut(s, y)
    xs = np.sort(np.unique(s))
    candidates = np.r_[xs[0] - 1, (xs[1:] + xs[:-1]) / 2, xs[-1] + 1]
    brute = max(balanced_accuracy_score(y, (s >= c).astype(int)) for c in candidates)
    assert score == pytest.approx(brute)
    assert balanced_accuracy_score(y, (s >= cut).astype(int)) == pytest.approx(brute)


def test_f1_cut_equals_a_brute_force_search_over_its_candidate_cuts():
    rng = np.random.default_rng(1)
    y = (rng.random(500) < 0.2).astype(int)
    s = rng.random(500) * 0.6 + 0.4 * y
    cut, f1 = best_f1_cut(s, y, n_cuts=150)
    candidates = np.unique(np.quantile(s, np.linspace(0, 1, 150)))
    brute = max(f1_score(y, (s > c).astype(int), zero_division=0) for c in candidates)
    assert f1 == pytest.approx(brute)
    assert f1_score(y, (s > cut).astype(int)) == pytest.approx(brute)


def test_class_offsets_equal_a_brute_force_search_and_beat_the_plain_argmax_when_classes_are_skewed():
    rng = np.random.default_rng(2)
    y = rng.choice(3, size=600, p=[0.8, 0.15, 0.05])
    logits = rng.normal(size=(600, 3)) + 1.5 * np.eye(3)[y] + np.array([2.0, 0.0, 0.0])   # biased towards class 0
    lp = logits - np.log(np.exp(logits).sum(1, keepdims=True))
    grid = np.linspace(-3, 3, 13)
    off, score = best_class_offsets(lp, y, grid)
    brute = max(balanced_accuracy_score(y, (lp + np.r_[0, a, b]).argmax(1)) for a in grid for b in grid)
    assert score == pytest.approx(brute)
    assert balanced_accuracy_score(y, (lp + off).argmax(1)) == pytest.approx(brute)
    assert score > balanced_accuracy_score(y, lp.argmax(1))


class _WindowData:
    """Validation windows for a ``WarningModule``: x (N, L, 3), y (N,)."""

    def __init__(self) -> None:
        g = torch.Generator().manual_seed(5)
        self.x = torch.randn(200, 10, 3, generator=g)
        self.y = (self.x[:, -1, 2] + 0.3 * torch.randn(200, generator=g) > 0.8).float()
        self.ids = {"train": ["a"], "val": ["b"], "test": ["c"]}

    def val_dataloader(self):
        return [{"x": self.x[i:i + 50], "y": self.y[i:i + 50]} for i in range(0, 200, 50)]


def test_the_lstm_cut_is_tuned_on_validation_by_the_baselines_code():
    torch.manual_seed(0)
    m = WarningModule("lstm", {"hidden_size": 8, "fc_sizes": [8]}, n_features=3).eval()
    assert float(m.decision_cut) == 0.5
    dm = _WindowData()
    with torch.no_grad():
        chosen = m.tune_decision(dm)
        prob = torch.sigmoid(m(dm.x)).numpy()
    y = dm.y.numpy().astype(int)
    candidates = np.unique(np.quantile(prob, np.linspace(0, 1, 200)))
    brute = max(f1_score(y, (prob > c).astype(int), zero_division=0) for c in candidates)
    assert chosen["val_f1_at_cut"] == pytest.approx(brute)
    assert float(m.decision_cut) == pytest.approx(chosen["cut"])



@pytest.mark.parametrize("rank, written", [(None, True), ("1", False)])
def test_only_the_writing_rank_puts_the_tuned_cut_into_the_checkpoint(tmp_path, monkeypatch, rank, written):
    """Under DDP every rank tunes the same cut; rank 0 of the job's run context rewrites ``best.ckpt`` and
    the others leave it (two writers of one temporary file raced: one rename found the file gone)."""
    if rank is None:
        monkeypatch.delenv("RANK", raising=False)
    else:
        monkeypatch.setenv("RANK", rank)
    torch.manual_seed(0)
    m = WarningModule("lstm", {"hidden_size": 8, "fc_sizes": [8]}, n_features=3)
    best = tmp_path / "best.ckpt"
    torch.save({"state_dict": m.state_dict()}, best)
    before = best.read_bytes()
    chosen = _tune_decision(m, _WindowData(), best, write=RunContext.detect().rank == 0)   # as fit_lightning_stage decides
    assert chosen["cut"] != 0.5 and float(m.decision_cut) == pytest.approx(chosen["cut"])
    saved = float(torch.load(best, map_location="cpu", weights_only=True)["state_dict"]["decision_cut"])
    assert (saved == pytest.approx(chosen["cut"])) is written and (best.read_bytes() == before) is not written
    assert sorted(p.name for p in tmp_path.iterdir()) == ["best.ckpt"]   # no temporary left behind

# -- convergence ---------------------------------------------------------------------------------


def test_still_improving_reads_the_history():
    assert still_improving([5, 4, 3, 2, 1], "min", window=2, stopped_early=False)
    assert not still_improving([5, 1, 2, 3, 4], "min", window=2, stopped_early=False)
    assert not still_improving([5, 4, 3, 2, 1], "min", window=2, stopped_early=True)
    assert still_improving([0.1, 0.5, 0.9], "max", window=1, stopped_early=False)


class _Falling(L.LightningModule):
    """A planted fit whose validation loss falls until step ``turn`` and rises after it."""

    def __init__(self, turn: int) -> None:
        super().__init__()
        self.w = torch.nn.Parameter(torch.zeros(1))
        self.turn = turn

    def training_step(self, batch, i):
        return (self.w - 1.0).pow(2).sum()

    def validation_step(self, batch, i):
        self.log("val_loss", float(abs(self.global_step - self.turn)))

    def configure_optimizers(self):
        return torch.optim.SGD(self.parameters(), lr=0.01)


def _fit_planted(tmp_path: Path, max_steps: int, patience: int) -> ConvergenceRecord:
    from lightning.pytorch.callbacks import EarlyStopping

    data = torch.utils.data.DataLoader(torch.zeros(2, 1), batch_size=1)
    conv = ConvergenceCallback("val_loss", "min", window=patience, folder=tmp_path)
    trainer = L.Trainer(accelerator="cpu", max_steps=max_steps, max_epochs=-1, logger=False, enable_progress_bar=False,
                        enable_model_summary=False, enable_checkpointing=False, num_sanity_val_steps=0, default_root_dir=str(tmp_path),
                        callbacks=[conv, EarlyStopping("val_loss", mode="min", patience=patience)])
    trainer.fit(_Falling(turn=40), data, data)
    assert conv.record is not None
    assert ConvergenceRecord.load(tmp_path) == conv.record   # saved by the global-zero process (a spawned fit's way back)
    return conv.record


def test_a_fit_cut_short_while_improving_is_flagged_and_a_converged_one_is_not(tmp_path):
    short = _fit_planted(tmp_path / "short", max_steps=20, patience=3)
    assert short.still_improving and not short.stopped_early
    assert short.best_step == short.last_step == 20
    full = _fit_planted(tmp_path / "full", max_steps=400, patience=3)
    assert not full.still_improving and full.stopped_early
    assert full.best_step == 40 and full.last_step < 400


# -- the stage runner stores the tuned decision and the record ------------------------------------


class _Dm(L.LightningDataModule):
    def __init__(self) -> None:
        super().__init__()
        self.w = _WindowData()
        self.ids = self.w.ids

    def _dl(self):
        return torch.utils.data.DataLoader([{"x": self.w.x[i], "y": self.w.y[i], "rec": 0, "t": i} for i in range(200)], batch_size=50)

    def train_dataloader(self):
        return self._dl()

    def val_dataloader(self):
        return self._dl()

    def predict_dataloader(self):
        return self._dl()


def _stage_config(tmp_path: Path, max_epochs: int):
    """A minimal fold config for ``run_stages`` (CPU trainer, val_loss monitor, a local mlflow store) and a fold run id."""
    import mlflow

    cfg = OmegaConf.create({
        "trainer": {"_target_": "lightning.Trainer", "accelerator": "cpu", "devices": 1, "max_epochs": max_epochs, "enable_progress_bar": False,
                    "enable_model_summary": False, "logger": None},
        "callbacks": {"monitor": "val_loss", "mode": "min", "early_stopping_patience": 2},
        "tracking": {"experiment": "recipe", "uri": f"sqlite:///{tmp_path / 'mlflow.db'}"},
        "logger": {"_target_": "lightning.pytorch.loggers.MLFlowLogger", "experiment_name": "recipe", "tracking_uri": f"sqlite:///{tmp_path / 'mlflow.db'}"},
    })
    mlflow.set_tracking_uri(cfg.tracking.uri)
    exp = mlflow.set_experiment("recipe")
    return cfg, mlflow.MlflowClient().create_run(exp.experiment_id).info.run_id


@pytest.mark.slow
def test_the_stage_runner_writes_the_tuned_cut_into_the_best_checkpoint_and_records_convergence(tmp_path):
    cfg, run_id = _stage_config(tmp_path, max_epochs=3)
    torch.manual_seed(0)
    stage = Stage("warn", lambda f: WarningModule("lstm", {"hidden_size": 8, "fc_sizes": [8]}, n_features=3, lr=1e-2))
    out = run_stages(cfg, [stage], _Dm(), 0, run_id, tmp_path / "fold", resume=False)
    cut = out.decisions["warn"]["cut"]
    assert cut != 0.5 and float(out.models["warn"].decision_cut) == pytest.approx(cut)
    ck = torch.load(tmp_path / "fold" / "best.ckpt", map_location="cpu", weights_only=True)
    assert float(ck["state_dict"]["decision_cut"]) == pytest.approx(cut)
    marker = json.loads((tmp_path / "fold" / "stage.json").read_text())
    assert marker["decision"]["cut"] == pytest.approx(cut)
    rec = out.convergence["warn"]
    assert rec.last_epoch == 2 and rec.n_validations == 3
    metrics = out.fit_metrics()
    assert metrics["decision.cut"] == pytest.approx(cut) and "convergence.still_improving" in metrics
    # resuming loads the same decision and record without refitting
    again = run_stages(cfg, [stage], _Dm(), 0, run_id, tmp_path / "fold", resume=True)
    assert again.decisions["warn"] == out.decisions["warn"] and again.convergence["warn"] == rec


class _OneClassValidation(WarningModule):
    """A classifier whose validation split cannot select it."""

    def validation_usable(self, dm) -> bool:
        return False


@pytest.mark.slow
def test_a_validation_split_that_cannot_select_the_model_is_not_monitored(tmp_path):
    cfg, run_id = _stage_config(tmp_path, max_epochs=2)
    stage = Stage("warn", lambda f: _OneClassValidation("lstm", {"hidden_size": 4, "fc_sizes": [4]}, n_features=3, lr=1e-2))
    out = run_stages(cfg, [stage], _Dm(), 0, run_id, tmp_path / "fold", resume=False)
    assert out.convergence["warn"].monitor == "train_loss"
    assert out.convergence["warn"].n_validations == 2    # one per epoch, on the training loss
