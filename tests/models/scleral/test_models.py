"""Networks and baselines: shapes, a numpy reference Kalman filter, streaming == batch."""

import numpy as np
import pytest
import torch

from datasets.scleral.datamodule import ScleralWarningDataModule, WarningTaskSpec
from datasets.store import open_store
from datasets.windows import WindowSpec
from models.registry import NETS
from models.scleral.baselines import InstantThresholdNet, KalmanForecastNet
from models.scleral.streaming import StreamingWarningPredictor
from models.scleral.warning_module import WarningModule
from tests.conftest import assert_distributed_batches_keep_their_size


def test_registry_lists_valid_names_on_error():
    import models.perforation.risk_classifier  # noqa: F401  (each family registers its networks on import)

    with pytest.raises(KeyError, match="valid: instant_threshold, kalman_forecast, linear_extrapolation, lstm, risk_gru, rnn"):
        NETS.build("transformer", input_size=3)


def test_lstm_shapes_and_paper_sizes():
    net = NETS.build("lstm", input_size=3)
    assert net(torch.zeros(7, 20, 3)).shape == (7,)
    assert net.rnn.hidden_size == 100 and [m.out_features for m in net.head if hasattr(m, "out_features")] == [100, 100, 1]


def test_threshold_decision_is_the_instantaneous_rule():
    x = torch.zeros(4, 5, 3)
    x[:, -1, 2] = torch.tensor([100.0, 159.9, 160.1, 300.0])
    assert (torch.sigmoid(InstantThresholdNet(160.0)(x)) > 0.5).tolist() == [False, False, True, True]


def numpy_cv_kalman(z, dt, q, r):
    """Textbook constant-velocity Kalman filter, written independently with numpy."""
    F = np.array([[1, dt], [0, 1]])
    Q = q * np.array([[dt**3 / 3, dt**2 / 2], [dt**2 / 2, dt]])
    H = np.array([[1.0, 0.0]])
    x = np.array([z[0], 0.0])
    P = np.diag([r, 1e4])
    for zk in z[1:]:
        x = F @ x
        P = F @ P @ F.T + Q
        S = H @ P @ H.T + r
        K = P @ H.T / S
        x = x + (K * (zk - H @ x)).ravel()
        P = (np.eye(2) - K @ H) @ P
    return x


def test_kalman_forecaster_matches_numpy_reference():
    rng = np.random.default_rng(0)
    z = np.cumsum(rng.normal(2, 3, (6, 20)), axis=1) + 100
    net = KalmanForecastNet(160.0, 0.1, horizon_samples=100, sample_rate_hz=200.0, step_s=0.025, accel_psd=1e4, meas_var=9.0)
    x = torch.zeros(6, 20, 3, dtype=torch.float64)
    x[:, :, 2] = torch.from_numpy(z)
    got = net.state(x[:, :, 2].float()).double().numpy()
    ref = np.stack([numpy_cv_kalman(zz, 0.025, 1e4, 9.0) for zz in z])
    np.testing.assert_allclose(got, ref, rtol=1e-4, atol=1e-3)
    # decision: fraction of the linear forecast above the threshold > 10 % (on the 200 Hz grid of the horizon)
    tau = np.arange(1, 101) / 200.0
    frac = ((ref[:, :1] + ref[:, 1:] * tau) > 160).mean(axis=1)
    assert ((net(x.float()) > 0).numpy() == (frac > 0.1)).all()


@pytest.mark.slow
@pytest.mark.parametrize("emit_every", [5, 1])
def test_streaming_predictor_equals_batch_model(smoke_store, emit_every):
    store = open_store(smoke_store)
    rid = store.recording_ids[-1]
    spec = WarningTaskSpec(200.0, WindowSpec(20, 5), horizon=100, threshold_mN=160.0, fraction=0.1, train_step=5, eval_step=emit_every)
    dm = ScleralWarningDataModule(store, store.recording_ids[:3], [], [rid], spec)
    dm.setup()
    torch.manual_seed(0)
    module = WarningModule("lstm", {}, n_features=3, task=spec.as_dict())
    module.set_normalizer(dm.mean, dm.std)
    module.eval()
    with torch.inference_mode():
        batch = [module.predict_step(b, 0) for b in dm.predict_dataloader()]
    t_batch = torch.cat([b["t"] for b in batch]).numpy()
    p_batch = torch.cat([b["prob"] for b in batch]).numpy()
    stream = StreamingWarningPredictor(module, history=20, stride=5, emit_every=emit_every)
    force = store.read(rid, "force")
    probs = {}
    for k, f in enumerate(force):
        stream.update(f)
        if k >= stream.span - 1 and (k - stream.span + 1) % emit_every == 0:
            probs[k] = stream.last_prob
    got = np.array([probs[t] for t in t_batch])
    np.testing.assert_allclose(got, p_batch, atol=2e-6)
    assert stream.warning == (probs[max(probs)] > 0.5)


def test_backbone_spec_feature_width_and_minimum_input():
    import torch

    from models.backbones import build_backbone

    model, spec = build_backbone("resnet18", "none", input_size=32)
    with torch.inference_mode():
        assert model(torch.zeros(2, 3, 32, 32)).shape == (2, spec.feature_dim)
    with pytest.raises(ValueError, match="at least 224"):
        build_backbone("vit_b_16", "none", input_size=32)


@pytest.mark.parametrize("shuffle", [False, True])
def test_the_window_loader_keeps_its_batch_size_under_ddp(smoke_store, shuffle):
    """Lightning's distributed sampler keeps the loader's batches of 500 (it drops a plain
    ``batch_sampler``: 3400 one-window steps an epoch instead of 14); one process sees the same batches."""
    store = open_store(smoke_store)
    spec = WarningTaskSpec(200.0, WindowSpec(20, 5), horizon=100, threshold_mN=160.0, fraction=0.1, train_step=5, eval_step=5)
    dm = ScleralWarningDataModule(store, store.recording_ids[:3], [], store.recording_ids[3:4], spec, batch_size=500, shuffle=shuffle)
    dm.setup()
    assert len(dm.sets["train"]) > 2 * 500
    assert_distributed_batches_keep_their_size(dm.train_dataloader(), 500)
    sizes = [len(b["y"]) for b in dm.train_dataloader()]
    assert sizes[:-1] == [500] * (len(sizes) - 1) and sum(sizes) == len(dm.sets["train"])
