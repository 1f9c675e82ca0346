"""The Lightning task base: normaliser buffers survive a checkpoint, each parameter group is clipped
on its own (one group: Lightning's clipping), the default optimiser is Adam over parameters(),
and a minimal subclass trains and logs train_loss / val_loss / its validation metric."""

from __future__ import annotations

import copy
from pathlib import Path

import lightning as L
import numpy as np
import pytest
import torch
from lightning.pytorch.callbacks import ModelCheckpoint
from torch import nn
from torchmetrics import MeanAbsoluteError

from models.task import TaskModule


class Tiny(TaskModule):
    """x (B, 3) -> y (B,); ``two_groups``: body and head as separate optimiser groups (head at lr / 10)."""

    def __init__(self, n_in: int = 3, lr: float = 1e-2, weight_decay: float = 1e-4, two_groups: bool = False) -> None:
        super().__init__()
        self.save_hyperparameters()
        self.body = nn.Linear(n_in, 4)
        self.head = nn.Linear(4, 1)
        self.add_normalizer("x", n_in)
        self.val_mae = MeanAbsoluteError()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(torch.tanh(self.body(self.normalize("x", x)))).squeeze(-1)

    def batch_loss(self, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
        out = self(batch["x"])
        return nn.functional.mse_loss(out, batch["y"]), out

    def update_val_metrics(self, batch: dict, output: torch.Tensor) -> dict[str, MeanAbsoluteError]:
        self.val_mae.update(output, batch["y"])
        return {"val_mae": self.val_mae}

    def param_groups(self) -> list[dict]:
        if not self.hparams.two_groups:
            return super().param_groups()
        return [{"params": list(self.body.parameters())}, {"params": list(self.head.parameters()), "lr": self.hparams.lr / 10}]


def _data(n: int = 16, seed: int = 0) -> list[dict[str, torch.Tensor]]:
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(n, 3, generator=g) * 5 + 10
    y = x.sum(-1) / 10 + 0.1 * torch.randn(n, generator=g)
    return [{"x": x[i], "y": y[i]} for i in range(n)]


def _trainer(tmp_path: Path, **kw) -> L.Trainer:
    return L.Trainer(accelerator="cpu", devices=1, max_epochs=kw.pop("max_epochs", 2), logger=False, enable_progress_bar=False,
                     enable_model_summary=False, deterministic=True, default_root_dir=str(tmp_path),
                     enable_checkpointing=kw.pop("enable_checkpointing", False), **kw)


def _fit(module: TaskModule, tmp_path: Path, **kw) -> L.Trainer:
    trainer = _trainer(tmp_path, **kw)
    loader = lambda seed: torch.utils.data.DataLoader(_data(seed=seed), batch_size=4)
    trainer.fit(module, loader(0), loader(1))
    return trainer


def test_normaliser_buffers_round_trip_through_a_checkpoint(tmp_path):
    m = Tiny()
    assert torch.equal(m.x_mean, torch.zeros(3)) and torch.equal(m.x_std, torch.ones(3))
    mean, std = np.array([10.0, 11.0, 9.5]), np.array([[5.0, 4.5, 5.5]])  # float64, any shape of 3 elements
    m.set_normalizer_stats("x", mean, std)
    assert m.x_mean.dtype == torch.float32 and m.x_std.shape == (3,)
    x = torch.randn(2, 3)
    torch.testing.assert_close(m.normalize("x", x), (x - torch.tensor(mean, dtype=torch.float32)) / torch.tensor(std, dtype=torch.float32).reshape(-1))
    assert {"x_mean", "x_std"} <= set(m.state_dict())
    trainer = _fit(m, tmp_path, max_epochs=1, limit_train_batches=1, limit_val_batches=1)
    trainer.save_checkpoint(tmp_path / "tiny.ckpt")
    loaded = Tiny.load_from_checkpoint(tmp_path / "tiny.ckpt", map_location="cpu")
    assert torch.equal(loaded.x_mean, m.x_mean) and torch.equal(loaded.x_std, m.x_std)
    assert dict(loaded.hparams) == dict(m.hparams)


def _set_grads(m: nn.Module, seed: int) -> None:
    g = torch.Generator().manual_seed(seed)
    for i, p in enumerate(m.parameters()):
        p.grad = torch.randn(p.shape, generator=g) * (10.0 if i < 2 else 0.3)  # body: large, head: small gradients


@pytest.mark.parametrize("algorithm", ["norm", "value"])
def test_each_group_is_clipped_on_its_own(algorithm):
    m = Tiny(two_groups=True)
    opt = m.configure_optimizers()
    expected = copy.deepcopy(m)
    _set_grads(m, 0)
    _set_grads(expected, 0)
    for group in (list(expected.body.parameters()), list(expected.head.parameters())):
        if algorithm == "norm":
            torch.nn.utils.clip_grad_norm_(group, 1.0)
        else:
            torch.nn.utils.clip_grad_value_(group, 1.0)
    m.configure_gradient_clipping(opt, 1.0, algorithm)
    for p, q in zip(m.parameters(), expected.parameters(), strict=True):
        assert torch.equal(p.grad, q.grad)
    if algorithm == "norm":  # the body is clipped to norm 1; the head, already below it, is untouched (one global norm would shrink it)
        norm = lambda ps: float(torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(p.grad) for p in ps])))
        assert norm(m.body.parameters()) == pytest.approx(1.0, rel=1e-5)
        _set_grads(expected, 0)
        assert all(torch.equal(p.grad, q.grad) for p, q in zip(m.head.parameters(), expected.head.parameters(), strict=True))


def test_no_clipping_without_a_clip_value():
    m = Tiny(two_groups=True)
    opt = m.configure_optimizers()
    _set_grads(m, 1)
    before = [p.grad.clone() for p in m.parameters()]
    m.configure_gradient_clipping(opt, None, None)
    assert all(torch.equal(p.grad, b) for p, b in zip(m.parameters(), before, strict=True))


def test_one_group_clipping_is_lightnings(tmp_path):
    """The same seeded run with the base's clipping and with LightningModule's gives the same weights (and clipping acts)."""
    states = []
    for clip, val in ((TaskModule.configure_gradient_clipping, 0.05), (L.LightningModule.configure_gradient_clipping, 0.05),
                      (TaskModule.configure_gradient_clipping, None)):
        torch.manual_seed(0)
        m = Tiny(lr=0.1)
        m.configure_gradient_clipping = clip.__get__(m)
        _fit(m, tmp_path, max_epochs=1, gradient_clip_val=val)
        states.append(m.state_dict())
    assert all(torch.equal(states[0][k], states[1][k]) for k in states[0])
    assert not torch.equal(states[0]["body.weight"], states[2]["body.weight"])


def test_one_group_optimiser_is_adam_over_parameters():
    torch.manual_seed(0)
    a = Tiny(lr=3e-3, weight_decay=1e-2)
    b = copy.deepcopy(a)
    opt_a = a.configure_optimizers()
    opt_b = torch.optim.Adam(b.parameters(), lr=3e-3, weight_decay=1e-2)
    assert isinstance(opt_a, torch.optim.Adam) and len(opt_a.param_groups) == 1
    assert {k: v for k, v in opt_a.param_groups[0].items() if k != "params"} == {k: v for k, v in opt_b.param_groups[0].items() if k != "params"}
    assert [id(p) for p in opt_a.param_groups[0]["params"]] == [id(p) for p in a.parameters()]
    for step in range(3):
        for m, opt in ((a, opt_a), (b, opt_b)):
            _set_grads(m, step)
            opt.step()
    assert all(torch.equal(p, q) for p, q in zip(a.parameters(), b.parameters(), strict=True))


def test_groups_take_their_own_settings_and_the_rest_from_hparams():
    opt = Tiny(lr=1e-2, weight_decay=1e-3, two_groups=True).configure_optimizers()
    assert [g["lr"] for g in opt.param_groups] == [1e-2, 1e-3] and [g["weight_decay"] for g in opt.param_groups] == [1e-3, 1e-3]


def test_a_module_without_parameters_is_not_optimised():
    class Empty(TaskModule):
        def __init__(self, lr: float = 0.0, weight_decay: float = 0.0) -> None:
            super().__init__()
            self.save_hyperparameters()

    with pytest.raises(ValueError, match="no parameters"):
        Empty().configure_optimizers()
    with pytest.raises(NotImplementedError, match="batch_loss"):
        Empty().batch_loss({})


def test_a_subclass_trains_and_logs(tmp_path):
    torch.manual_seed(0)
    m = Tiny(lr=5e-2)
    before = copy.deepcopy(m.state_dict())
    ckpt = ModelCheckpoint(dirpath=str(tmp_path / "ckpt"), monitor="val_loss")
    trainer = _fit(m, tmp_path, callbacks=[ckpt], enable_checkpointing=True)
    assert {"train_loss", "val_loss", "val_mae"} <= set(trainer.callback_metrics)
    assert set(trainer.progress_bar_metrics) >= {"train_loss", "val_loss"} and "val_mae" not in trainer.progress_bar_metrics
    assert "train_loss_step" not in trainer.logged_metrics  # epoch means only
    assert ckpt.best_model_score is not None and Path(ckpt.best_model_path).exists()
    assert not torch.equal(before["body.weight"], m.body.weight.detach())


def test_the_base_names_no_family():
    text = (Path(__file__).resolve().parents[2] / "models" / "task.py").read_text().lower()
    assert not any(f in text for f in ("scleral", "perforation", "palpation"))
