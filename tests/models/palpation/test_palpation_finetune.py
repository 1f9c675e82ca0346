"""End-to-end fine-tuning of the palpation backbone: the fine-tuned model starts as the frozen one
(the same features, the same prediction), the backbone's weights train while BatchNorm keeps its
statistics, activation checkpointing leaves the gradients unchanged, and a checkpoint restores the
fine-tuned weights; per-recording feature centring agrees between the cached and trainable paths."""

from __future__ import annotations

import copy

import lightning as L
import numpy as np
import pytest
import torch

from datasets.palpation.datamodule import InputSpec, PalpationDataModule, collate
from datasets.palpation.generate import recording_plan, simulate_store
from datasets.palpation.sequences import SequenceSpec
from datasets.store.reader import open_store
from models.backbones import build_backbone
from models.palpation.module import PalpationModule
from models.video_encoder import VideoEncoder, center_per_recording


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    plan = recording_plan(["O1"], 1)
    return open_store(simulate_store(tmp_path_factory.mktemp("ft") / "p.h5", plan, 3.0, 32, seed=3, progress=False))


def _dm(store, cache, finetune: bool, video_norm: str = "train") -> PalpationDataModule:
    ids = store.recording_ids
    dm = PalpationDataModule(store, ids[3:], ids[2:3], ids[:2], SequenceSpec(6.0), InputSpec(), "resnet18", "none", 32, str(cache),
                             batch_size=2, progress=False, video_norm=video_norm, finetune=finetune)
    dm.setup()
    return dm


def _module(dm: PalpationDataModule, video_norm: str = "train") -> PalpationModule:
    finetune = {"backbone": "resnet18", "input_size": 32, "lr": 1e-3, "chunk": 7, "checkpointing": True} if dm.finetune else None
    torch.manual_seed(5)
    m = PalpationModule(dm.video_dim, 18, True, "bilstm", 8, 16, 1, 0.0, 1e-3, 1e-4, video_norm=video_norm, finetune=finetune)
    m.set_normalizer(dm.stats)
    return m


@pytest.mark.slow
@pytest.mark.parametrize("video_norm", ["train", "recording"])
def test_finetuned_model_starts_as_the_frozen_one(store, tmp_path, video_norm):
    frozen_dm, ft_dm = _dm(store, tmp_path, False, video_norm), _dm(store, tmp_path, True, video_norm)
    for key in ("video", "imu", "modulus"):
        for a, b in zip(frozen_dm.stats.get(key, ()), ft_dm.stats.get(key, ()), strict=True):
            np.testing.assert_array_equal(a, b)
    frozen, ft = _module(frozen_dm, video_norm).eval(), _module(ft_dm, video_norm).eval()
    assert ft.encoder is not None and frozen.encoder is None
    ft.net.load_state_dict(frozen.net.state_dict())
    b_frozen, b_ft = next(iter(frozen_dm.predict_dataloader())), next(iter(ft_dm.predict_dataloader()))
    assert b_ft["frames"].dtype == torch.uint8 and b_ft["frames"].shape[2:] == (3, 32, 32)
    with torch.no_grad():
        np.testing.assert_allclose(ft.video_features(b_ft).numpy(), b_frozen["video"].numpy(), atol=2e-5)
        np.testing.assert_allclose(ft(b_ft).numpy(), frozen(b_frozen).numpy(), atol=2e-5)


def test_centring_uses_the_valid_steps_only():
    x = torch.randn(2, 5, 3)
    mask = torch.tensor([[1, 1, 1, 0, 0], [1, 1, 1, 1, 1]], dtype=torch.bool)
    c = center_per_recording(x, mask)
    torch.testing.assert_close(c[0, :3], x[0, :3] - x[0, :3].mean(0))
    torch.testing.assert_close(c[1], x[1] - x[1].mean(0))


@pytest.mark.slow
def test_checkpointing_keeps_the_gradients():
    backbone, _ = build_backbone("resnet18", "none")
    frames = torch.randint(0, 256, (2, 5, 3, 32, 32), dtype=torch.uint8)
    grads = []
    for ckpt in (False, True):
        enc = VideoEncoder(copy.deepcopy(backbone), 32, chunk=3, checkpointing=ckpt).train()
        enc(frames).square().sum().backward()
        grads.append(enc.backbone.conv1.weight.grad.clone())
    scale = float(grads[0].abs().max())
    assert scale > 0
    torch.testing.assert_close(grads[0], grads[1], rtol=1e-4, atol=1e-5 * scale)  # float32 summation order only


@pytest.mark.slow
def test_finetuning_trains_the_backbone_and_is_restored(store, tmp_path):
    dm = _dm(store, tmp_path, True)
    module = _module(dm)
    before = copy.deepcopy(module.encoder.backbone.state_dict())
    lrs = [g["lr"] for g in module.configure_optimizers().param_groups]
    assert lrs == [1e-3, 1e-3] and len(module.configure_optimizers().param_groups[1]["params"]) > 0
    trainer = L.Trainer(max_steps=3, logger=False, enable_checkpointing=False, enable_progress_bar=False, enable_model_summary=False,
                        accelerator="cpu", limit_val_batches=0)
    trainer.fit(module, datamodule=dm)
    after = module.encoder.backbone.state_dict()
    assert not torch.equal(before["conv1.weight"], after["conv1.weight"])  # the backbone trained
    torch.testing.assert_close(before["bn1.running_mean"], after["bn1.running_mean"])  # BatchNorm statistics kept
    assert not module.encoder.backbone.training
    path = tmp_path / "ft.ckpt"
    trainer.save_checkpoint(str(path))
    loaded = PalpationModule.load_from_checkpoint(str(path), map_location="cpu").eval()
    torch.testing.assert_close(loaded.encoder.backbone.state_dict()["conv1.weight"], after["conv1.weight"])
    batch = collate([dm.items[r] for r in dm.ids["test"]])
    with torch.no_grad():
        torch.testing.assert_close(loaded(batch), module.eval()(batch))


@pytest.mark.slow
def test_gradient_clipping_is_per_parameter_group(store, tmp_path):
    """With a frozen backbone (one group) it is Lightning's global clipping; with a fine-tuned one
    the head's gradient norm is clipped without the backbone's."""
    dm = _dm(store, tmp_path, True)
    module = _module(dm).train()
    batch = collate([dm.items[r] for r in dm.ids["train"][:2]])
    module._loss(module(batch), batch).backward()
    opt = module.configure_optimizers()
    head = [p for p in module.net.parameters() if p.grad is not None]
    expected = [p.grad.clone() for p in head]
    norm = float(torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in expected])))
    module.configure_gradient_clipping(opt, 0.5, "norm")
    scale = min(1.0, 0.5 / (norm + 1e-6))
    for p, g in zip(head, expected, strict=True):
        torch.testing.assert_close(p.grad, g * scale, rtol=1e-5, atol=1e-8)
    enc = [p.grad for p in module.encoder.parameters() if p.grad is not None]
    assert float(torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g) for g in enc]))) <= 0.5 + 1e-4
