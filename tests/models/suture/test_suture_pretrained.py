"""The ImageNet-initialised suture encoder: it starts from the offline ImageNet weights, its
backbone receives gradients and trains at its own (lower) rate, batch-norm statistics stay frozen,
and the module's prediction is in N (target standardisation undone)."""

from __future__ import annotations

import pytest
import torch

from models.backbones import build_backbone
from models.suture.module import FrameForceModule


def _module(**kw) -> FrameForceModule:
    torch.manual_seed(0)
    return FrameForceModule("pretrained", {"backbone": "efficientnet_lite0", "weights": "imagenet", "input_hw": (64, 64), **kw},
                            lr=1e-3, backbone_lr=1e-4)


def test_the_encoder_starts_from_the_imagenet_weights():
    m = _module()
    ref, _ = build_backbone("efficientnet_lite0", "imagenet", 64)
    for (k, a), (_, b) in zip(m.net.backbone.state_dict().items(), ref.state_dict().items(), strict=True):
        assert torch.equal(a, b), k


@pytest.mark.slow
def test_the_backbone_receives_gradients_at_its_own_rate_and_keeps_its_batchnorm_statistics():
    m = _module()
    m.set_normalizer_stats("target", torch.tensor([2.0]).numpy(), torch.tensor([0.5]).numpy())
    groups = m.param_groups()
    assert groups[0]["lr"] == 1e-4 and "lr" not in groups[1]
    assert {id(p) for p in groups[0]["params"]} == {id(p) for p in m.net.backbone.parameters()}
    bn = next(mod for mod in m.net.backbone.modules() if isinstance(mod, torch.nn.BatchNorm2d))
    running = bn.running_mean.clone()
    m.train()
    assert not bn.training                      # frozen statistics while the weights train
    batch = {"image": torch.rand(4, 3, 48, 64) * 2 - 1, "y": torch.tensor([1.0, 2.0, 3.0, 2.5])}
    loss, pred = m.batch_loss(batch)
    loss.backward()
    grads = [p.grad for p in m.net.backbone.parameters() if p.requires_grad]
    assert grads and all(g is not None for g in grads) and sum(float(g.abs().sum()) for g in grads) > 0
    assert torch.equal(bn.running_mean, running)
    # the loss is the standardised residual, the prediction is in N
    torch.testing.assert_close(loss, (((pred - batch["y"]) / 0.5) ** 2).mean())


def test_a_frozen_palpation_backbone_has_no_trainable_encoder():
    from models.palpation.module import PalpationModule

    frozen = PalpationModule(video_dim=8, imu_dim=4, use_modulus=False, temporal="lstm", hidden=4, proj=4, n_out=1)
    assert frozen.encoder is None and all(not n.startswith("encoder") for n, _ in frozen.named_parameters())
