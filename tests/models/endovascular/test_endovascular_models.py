"""The endovascular networks against the paper's description and independent references: the
action CNN's layer layout (8 conv, max-pool after conv 1, 2, 5, two FC), the force CNN's current
value fed again into FC1 (Eq. 4), the learning-rate schedule (0.005 x 0.909 per step down to 1e-4,
hand-computed), the threshold baseline against a brute-force search scored by scikit-learn, and a
short fit that learns a separable toy problem."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from sklearn.metrics import balanced_accuracy_score
from torch import nn

from models.endovascular.baselines import ThresholdForceMode, best_threshold
from models.endovascular.module import ActionModule, ForceModeModule, paper_lr
from models.endovascular.networks import ActionNet, ForceModeNet


def test_action_net_has_eight_convs_pooled_after_1_2_5_and_two_fc():
    net = ActionNet((32, 48), channels=(4, 4, 8, 8, 8, 8, 8, 8), hidden=16)
    layers = list(net.features)
    convs = [i for i, m in enumerate(layers) if isinstance(m, nn.Conv2d)]
    pools = [i for i, m in enumerate(layers) if isinstance(m, nn.MaxPool2d)]
    assert len(convs) == 8 and len(pools) == 3
    # the conv each pool follows (1-based)
    assert [sum(c < p for c in convs) for p in pools] == [1, 2, 5]
    assert [m for m in net.modules() if isinstance(m, nn.Linear)] == [net.fc1, net.fc2]
    out = net(torch.rand(3, 1, 32, 48))
    assert out.shape == (3, 5)
    assert net.flat_dim == 8 * 4 * 6
    with pytest.raises(ValueError, match="divisible by 8"):
        ActionNet((30, 48))
    with pytest.raises(ValueError, match="8 conv layers"):
        ActionNet((32, 32), channels=(4, 4))


def test_force_net_feeds_the_current_value_into_fc1():
    torch.manual_seed(0)
    net = ForceModeNet(window=50, channels=(4, 8), kernel=5, fc=(16, 8))
    assert net.fc1.in_features == 8 * 50 + 1
    with torch.no_grad():  # silence the conv path: only the current value (last column) can reach the output
        for m in net.conv:
            if isinstance(m, nn.Conv1d):
                m.weight.zero_()
                m.bias.zero_()
    x = torch.randn(6, 50)
    y = x.clone()
    y[:, :-1] = torch.randn(6, 49)  # other history, same current value
    assert torch.allclose(net(x), net(y))
    z = x.clone()
    z[:, -1] += 3.0
    assert not torch.allclose(net(x), net(z))
    with pytest.raises(ValueError, match="force window of 40"):
        net(torch.zeros(2, 40))


def test_learning_rate_schedule_is_the_papers():
    assert paper_lr(0, 5e-3, 0.909, 1e-4) == pytest.approx(5e-3)
    assert paper_lr(1, 5e-3, 0.909, 1e-4) == pytest.approx(4.545e-3)
    assert paper_lr(10, 5e-3, 0.909, 1e-4) == pytest.approx(5e-3 * 0.909**10)
    assert paper_lr(41, 5e-3, 0.909, 1e-4) == pytest.approx(1.00021e-4, rel=1e-4)  # 5e-3 * 0.909^41, just above the floor
    assert paper_lr(42, 5e-3, 0.909, 1e-4) == pytest.approx(1e-4)  # 5e-3 * 0.909^42 = 9.09e-5 < floor
    m = ActionModule((16, 16), channels=(2,) * 8, hidden=4)
    conf = m.configure_optimizers()
    opt, sched = conf["optimizer"], conf["lr_scheduler"]["scheduler"]
    assert conf["lr_scheduler"]["interval"] == "step"
    seen = []
    for _ in range(60):
        seen.append(opt.param_groups[0]["lr"])
        opt.step()
        sched.step()
    assert seen[0] == pytest.approx(5e-3) and seen[3] == pytest.approx(5e-3 * 0.909**3) and seen[-1] == pytest.approx(1e-4)


def test_threshold_matches_brute_force_scored_by_sklearn():
    rng = np.random.default_rng(3)
    y = (rng.random(300) < 0.2).astype(int)
    cur = np.where(y == 1, rng.normal(0.5, 0.15, 300), rng.normal(0.25, 0.1, 300)).round(3)
    thr, score = best_threshold(cur, y)
    cands = np.unique(cur)
    brute = max(balanced_accuracy_score(y, (cur >= c).astype(int)) for c in cands)
    assert score == pytest.approx(brute)
    assert balanced_accuracy_score(y, (cur >= thr).astype(int)) == pytest.approx(brute)
    rule = ThresholdForceMode().fit(np.stack([np.zeros(300), cur], 1), y)
    assert rule.threshold_n == pytest.approx(thr)
    assert rule.predict_mode(np.array([0.0, thr + 1e-6])) == 1 and rule.predict_mode(np.array([0.0, thr - 1e-3])) == 0


def test_threshold_save_load_roundtrip(tmp_path):
    rule = ThresholdForceMode(0.31, 0.8)
    back = ThresholdForceMode.load(rule.save(tmp_path / "t.json"))
    assert back.threshold_n == 0.31 and back.train_balanced_accuracy == 0.8
    # one class only: never abnormal
    assert best_threshold(np.array([0.1, 0.2]), np.array([0, 0]))[0] == float("inf")


@pytest.mark.slow
def test_modules_learn_a_separable_toy_problem():
    torch.manual_seed(0)
    n = 64
    y = torch.randint(0, 2, (n,))
    img = torch.zeros(n, 1, 16, 16)
    img[y == 0, :, :, :8] = 1.0  # the bright half tells the class
    img[y == 1, :, :, 8:] = 1.0
    m = ActionModule((16, 16), channels=(4,) * 8, hidden=16, n_actions=5, dropout=0.0, lr=5e-3, min_lr=1e-3)
    opt = m.configure_optimizers()["optimizer"]
    for _ in range(60):
        loss, _ = m.batch_loss({"image": img, "y": y})
        opt.zero_grad()
        loss.backward()
        opt.step()
    pred = m.predict_step({"image": img, "y": y}, 0)
    assert (pred["pred"] == y).float().mean() > 0.95
    assert torch.allclose(pred["prob"].sum(-1), torch.ones(n))
    f = ForceModeModule(window=10, channels=(4, 4), kernel=3, fc=(8, 8), lr=5e-3, min_lr=1e-3)
    f.set_force_stats(0.2, 0.1)
    w = torch.rand(n, 10) * 0.1 + 0.2
    yf = torch.randint(0, 2, (n,))
    w[yf == 1, -1] += 0.3  # abnormal: a jump at the current value
    opt = f.configure_optimizers()["optimizer"]
    for _ in range(150):
        loss, _ = f.batch_loss({"window": w, "y": yf})
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert (f.predict_step({"window": w, "y": yf}, 0)["pred"] == yf).float().mean() > 0.95


def test_validation_loss_is_the_class_weighted_loss_of_the_whole_epoch():
    """val_loss = sum(w_y nll) / sum(w_y) over every validation window (sklearn's log_loss with the class
    weights as sample weights), not a mean of per-batch means: most batches hold no rare window."""
    import lightning as L
    from sklearn.metrics import log_loss
    from torch.utils.data import DataLoader

    torch.manual_seed(0)
    m = ForceModeModule(window=50, class_weight=[0.5, 25.0])
    m.set_force_stats(0.1, 0.05)
    g = torch.Generator().manual_seed(1)
    x = 0.1 + 0.05 * torch.randn(1000, 50, generator=g)
    y = torch.zeros(1000, dtype=torch.long)
    y[[3, 7, 900]] = 1                                                   # the rare mode in 2 of 8 batches
    batches = [{"window": x[i:i + 128], "y": y[i:i + 128]} for i in range(0, 1000, 128)]
    trainer = L.Trainer(logger=False, enable_progress_bar=False, enable_model_summary=False, enable_checkpointing=False)
    (res,) = trainer.validate(m, DataLoader(batches, batch_size=None), verbose=False)
    with torch.no_grad():
        p = torch.softmax(m(x), -1).numpy()
    w = np.where(y.numpy() == 1, 25.0, 0.5)
    assert res["val_loss"] == pytest.approx(log_loss(y.numpy(), p, sample_weight=w, labels=[0, 1]), rel=1e-4)
    per_batch = np.mean([log_loss(b["y"].numpy(), p[i * 128:(i + 1) * 128], sample_weight=w[i * 128:(i + 1) * 128], labels=[0, 1])
                         for i, b in enumerate(batches)])
    assert abs(res["val_loss"] - per_batch) > 1e-3                     # the former mean of batch means differs
