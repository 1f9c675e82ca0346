"""Exported predictors (pipelines/export.py): TorchScript and onnxruntime give the outputs of the eager
PyTorch model (scikit-learn for the SVM) on random and real-shaped inputs; the streaming step carries
its state over a sequence of samples as ``StreamingWarningPredictor`` does; ``evaluate.py mode=export``
writes the files and the manifest. Small fresh models (no training)."""

from __future__ import annotations

import json
import subprocess
import sys
import warnings

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from models.palpation.module import PalpationModule
from models.perforation.risk_classifier import RiskClassifierModule
from models.perforation.risk_svm import RiskSVM
from models.scleral.streaming import StreamingWarningPredictor
from models.scleral.warning_module import WarningModule
from pipelines.export import ExportSpec, export_spec, family_exporter, ort_session, run_export
from tests.conftest import ROOT

TASK = {"sample_rate_hz": 200.0, "history": {"history": 6, "stride": 3}, "horizon": 20, "threshold_mN": 160.0,
        "fraction": 0.1, "train_step": 5, "eval_step": 4}


def _jit_load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        return torch.jit.load(str(path))


def _warning_module(seed: int = 0) -> WarningModule:
    torch.manual_seed(seed)
    m = WarningModule("lstm", {"hidden_size": 8, "fc_sizes": [8]}, n_features=3, task=TASK)
    m.set_normalizer(np.array([5.0, -20.0, 70.0]), np.array([50.0, 60.0, 40.0]))
    return m.eval()


def _export(spec: ExportSpec, tmp_path):
    m = export_spec(spec, tmp_path, tmp_path / "best.ckpt", 17, "test")
    return m, _jit_load(tmp_path / m["files"]["torchscript"]), ort_session(tmp_path / m["files"]["onnx"])


def test_scleral_streaming_step_carries_state_like_the_streaming_predictor(tmp_path):
    from pipelines.families.scleral.export import streaming_spec

    module = _warning_module()
    manifest, ts, ort = _export(streaming_spec(module), tmp_path)
    span, emit = manifest["span"], manifest["emit_every"]
    assert span == (6 - 1) * 3 + 1 and emit == 4
    assert [i["name"] for i in manifest["inputs"]] == ["window", "force_xy"] and manifest["inputs"][0]["shape"] == [1, span, 3]

    stream = np.random.default_rng(3).normal([10.0, -30.0], [80.0, 80.0], size=(span + 30, 2)).astype(np.float32)
    ref = StreamingWarningPredictor(module, 6, 3, emit)
    w_ts = torch.zeros(1, span, 3)
    w_ort = np.zeros((1, span, 3), dtype=np.float32)
    got_ts, got_ort, want = [], [], []
    for k, f in enumerate(stream):
        ref.update(f)
        with torch.no_grad():
            w_ts, p_ts = ts(w_ts, torch.from_numpy(f[None]))
        w_ort, p_ort = ort.run(["window_next", "prob"], {"window": w_ort, "force_xy": f[None]})
        if k >= span - 1 and (k - (span - 1)) % emit == 0:   # the manifest's schedule
            want.append(ref.last_prob)
            got_ts.append(float(p_ts[0]))
            got_ort.append(float(p_ort[0]))
    assert len(want) == 1 + 30 // emit
    np.testing.assert_allclose(got_ts, want, rtol=1e-5, atol=1e-6)
    np.testing.assert_allclose(got_ort, want, rtol=1e-5, atol=1e-6)
    # the carried window is the last span samples with their magnitude
    last = stream[-span:]
    np.testing.assert_allclose(w_ort[0], np.c_[last, np.hypot(last[:, 0], last[:, 1])], rtol=1e-6)


def test_perforation_gru_matches_eager_on_any_batch(tmp_path):
    from pipelines.families.perforation.export import gru_spec

    torch.manual_seed(0)
    m = RiskClassifierModule("risk_gru", {"hidden_size": 8, "fc_sizes": [8]}, n_features=6, task={"history": 5, "history_stride": 2})
    m.set_normalizer(np.array([1.0, 0.5, 2.0, 0.0, 0.8, 0.01]), np.array([0.7, 2.0, 3.0, 50.0, 0.2, 0.05]))
    m.eval()
    manifest, ts, ort = _export(gru_spec(m), tmp_path)
    assert manifest["inputs"][0]["shape"] == ["batch", 5, 6] and manifest["history_stride"] == 2
    rng = np.random.default_rng(1)
    for x in (rng.normal(size=(1, 5, 6)), rng.normal([1.0, 0.5, 2.0, 0.0, 0.8, 0.01], [0.7, 2.0, 3.0, 50.0, 0.2, 0.05], size=(7, 5, 6))):
        x = x.astype(np.float32)
        with torch.no_grad():
            want = m(torch.from_numpy(x)).numpy()
            got_ts, prob_ts = (t.numpy() for t in ts(torch.from_numpy(x)))
        got_ort, prob_ort = ort.run(["logits", "prob"], {"features": x})
        np.testing.assert_allclose(got_ts, want, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(got_ort, want, rtol=1e-5, atol=1e-5)
        np.testing.assert_allclose(prob_ort, torch.softmax(torch.from_numpy(want), -1).numpy(), rtol=1e-5, atol=1e-6)


@pytest.fixture(scope="module")
def svm():
    rng = np.random.default_rng(0)
    X = rng.normal(size=(400, 7)) * [1.0, 3.0, 0.5, 10.0, 0.2, 1.0, 2.0] + [2.0, 0, 0, 0, 1.0, 0, 3.0]   # the front end's 7 columns
    z = X[:, 0] + 0.3 * X[:, 1] + 0.2 * rng.normal(size=400)
    y = (z > 1.5).astype(int) + (z > 3.0)
    return RiskSVM(C=3.0, columns=[0, 1, 4]).fit(X, y), X


def test_svm_export_reproduces_scikit_learn(svm, tmp_path):
    from pipelines.families.perforation.export import svm_spec

    model, X = svm
    manifest, ts, ort = _export(svm_spec(model), tmp_path)
    assert manifest["columns_used"] == [0, 1, 4] and manifest["inputs"][0] == {"name": "features", "dtype": "float64", "shape": ["batch", 7]}
    rng = np.random.default_rng(5)
    for Xq in (X, rng.normal(X.mean(0), 2 * X.std(0), size=(500, 7)), X[:1]):
        want = model.predict(Xq)                         # scikit-learn's SVC.predict
        model.svc.decision_function_shape = "ovo"     # the fitted SVC's own one-vs-one values
        dec = model.svc.decision_function(model.scaler.transform(Xq[:, [0, 1, 4]]))
        model.svc.decision_function_shape = "ovr"
        lvl_ts, dec_ts = (t.numpy() for t in ts(torch.from_numpy(Xq)))
        lvl_ort, dec_ort = ort.run(["level", "decision"], {"features": Xq})
        np.testing.assert_array_equal(lvl_ts, want)
        np.testing.assert_array_equal(lvl_ort, want)
        np.testing.assert_allclose(dec_ts, np.atleast_2d(dec), rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(dec_ort, np.atleast_2d(dec), rtol=1e-9, atol=1e-9)
    assert len(set(model.predict(X))) == 3


@pytest.mark.parametrize("temporal,inputs", [("bilstm", dict(video_dim=12, imu_dim=18, use_modulus=True)),
                                             ("gru", dict(video_dim=0, imu_dim=18, use_modulus=False, kin_dim=4))])
def test_palpation_network_matches_eager_on_any_length(temporal, inputs, tmp_path):
    from pipelines.families.palpation.export import palpation_spec

    torch.manual_seed(0)
    m = PalpationModule(temporal=temporal, hidden=8, proj=8, n_out=3, **inputs).eval()
    rng = np.random.default_rng(2)
    dims = {"video": inputs["video_dim"], "imu": inputs["imu_dim"], "kinematics": inputs.get("kin_dim", 0)}
    stats = {n: (rng.normal(size=d), rng.uniform(0.5, 2.0, d)) for n, d in dims.items() if d}
    stats["modulus"] = (np.array([80.0]), np.array([30.0]))
    m.set_normalizer(stats)
    manifest, ts, ort = _export(palpation_spec(m, steps=40), tmp_path)
    names = [i["name"] for i in manifest["inputs"]]
    for B, T in ((1, 360), (2, 17)):
        batch = {n: rng.normal(stats[n][0], stats[n][1], size=(B, T, d)).astype(np.float32) for n, d in dims.items() if d}
        batch["modulus"] = rng.uniform(30, 150, size=B).astype(np.float32)
        batch["mask"] = np.ones((B, T), dtype=bool)
        with torch.no_grad():
            want = m({k: torch.from_numpy(v) for k, v in batch.items()}).numpy()
            got_ts = ts(*[torch.from_numpy(batch[n]) for n in names]).numpy()
        (got_ort,) = ort.run(["force"], {n: batch[n] for n in names})
        assert want.shape == (B, T, 3)
        np.testing.assert_allclose(got_ts, want, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(got_ort, want, rtol=1e-4, atol=1e-5)


@pytest.mark.slow
def test_run_export_writes_files_and_manifest_next_to_the_checkpoint(svm, tmp_path):
    model, X = svm
    model.meta = {"front_end": {"sample_rate_hz": 1000.0}, "task": {"history": 1}}
    ckpt = model.save(tmp_path / "fold0" / "best.skops")
    cfg = OmegaConf.create({"checkpoint": {"path": str(ckpt)}, "dataset": {"family": "perforation"}, "export": {"dir": None, "opset": 17}})
    (manifest,) = run_export(cfg)
    out = tmp_path / "fold0" / "export"
    assert sorted(p.name for p in out.iterdir()) == ["risk_svm.json", "risk_svm.onnx", "risk_svm.pt"]   # no temporary file left
    on_disk = json.loads((out / "risk_svm.json").read_text())
    assert on_disk == json.loads(json.dumps(manifest)) and on_disk["source_checkpoint"] == str(ckpt)
    assert on_disk["front_end"] == {"sample_rate_hz": 1000.0} and on_disk["normalisation"]["inside_graph"]
    assert max(on_disk["parity_on_example"]["onnxruntime"].values()) < 1e-9


def test_exporter_errors_name_the_problem(tmp_path):
    with pytest.raises(ModuleNotFoundError, match="family 'suture' has no exporter.*families with one: palpation, perforation, scleral"):
        family_exporter(OmegaConf.create({"family": "suture"}))
    with pytest.raises(ModuleNotFoundError, match="unknown family 'nofamily'"):
        family_exporter(OmegaConf.create({"family": "nofamily"}))
    cfg = OmegaConf.create({"checkpoint": {"path": str(tmp_path / "missing.ckpt")}, "dataset": {"family": "perforation"}})
    with pytest.raises(FileNotFoundError, match="checkpoint.path: .*missing.ckpt"):
        run_export(cfg)
    rule = tmp_path / "best.json"
    rule.write_text("{}")
    with pytest.raises(ValueError, match="force-ratio rule"):
        run_export(OmegaConf.create({"checkpoint": {"path": str(rule)}, "dataset": {"family": "perforation"}}))


def test_a_checkpoint_of_another_family_is_refused_with_a_located_message(tmp_path):
    """A scleral network's checkpoint given to the perforation and palpation exporters: no raw torch
    error, a message naming the file, the family and what the file holds."""
    module = _warning_module(1)
    ckpt = tmp_path / "best.ckpt"
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams), "pytorch-lightning_version": "2.6.6"}, ckpt)
    for family in ("perforation", "palpation"):
        cfg = OmegaConf.create({"checkpoint": {"path": str(ckpt)}, "dataset": {"family": family}, "export": {"dir": str(tmp_path / "out"), "opset": 17}})
        with pytest.raises(ValueError, match=f"'{ckpt}' is not a checkpoint the {family} exporter reads .*Lightning checkpoint with hyper-parameters"):
            run_export(cfg)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())   # nothing half-written


@pytest.mark.slow
def test_evaluate_mode_export_cli(tmp_path):
    """The entry point on a Lightning checkpoint of a fresh scleral module (hyper-parameters and state dict)."""
    module = _warning_module(1)
    ckpt = tmp_path / "ck" / "best.ckpt"
    ckpt.parent.mkdir()
    torch.save({"state_dict": module.state_dict(), "hyper_parameters": dict(module.hparams), "pytorch-lightning_version": "2.6.6"}, ckpt)
    out = tmp_path / "out"
    proc = subprocess.run([sys.executable, "evaluate.py", "dataset=scleral", "mode=export", f"checkpoint.path={ckpt}", f"export.dir={out}",
                           f"paths.root={tmp_path}", f"tracking.uri=sqlite:///{tmp_path}/mlflow.db", f"hydra.run.dir={tmp_path}/hydra"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    manifest = json.loads((out / "streaming_step.json").read_text())
    assert manifest["family"] == "scleral" and manifest["source_checkpoint"] == str(ckpt) and manifest["sample_rate_hz"] == 200.0
    window = np.random.default_rng(0).normal(50, 30, size=(1, manifest["span"], 3)).astype(np.float32)
    _, prob = ort_session(out / "streaming_step.onnx").run(None, {"window": window, "force_xy": np.array([[10.0, 20.0]], np.float32)})
    x = np.concatenate([window[:, 1:], [[[10.0, 20.0, np.hypot(10.0, 20.0)]]]], 1)[:, ::3]
    with torch.no_grad():
        want = torch.sigmoid(module(torch.from_numpy(x.astype(np.float32)))).numpy()
    np.testing.assert_allclose(prob, want, rtol=1e-5, atol=1e-6)
