"""The endovascular family's fold data and adapter on a tiny store written here: the 15x
augmentation (flip / rotation against numpy references, copy 0 the original, the pool size) built
from the training split only - no augmented copy of a test-phantom sample is in training, checked by
provenance and by content -; force windows against hand slicing; the training-data choice by case;
evaluate_fold's metrics against scikit-learn on its saved predictions."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch
from omegaconf import OmegaConf
from sklearn.metrics import accuracy_score, balanced_accuracy_score

from core.errors import DataValidationError
from datasets.endovascular.augment import AugmentSpec, CopyParams, copy_params, pool_item, transform
from datasets.endovascular.datamodule import EndovascularDataModule, ForceWindowSpec, select_cases
from datasets.endovascular.schema import ENDOVASCULAR_SCHEMA
from datasets.store.reader import open_store
from datasets.store.writer import StoreWriter
from pipelines.fold_loop import write_evaluation_tables

HW = 16


def _recording(rng, index: int, n: int = 6, k: int = 180, bad_action: bool = False):
    base = 40 if index == 0 else 200  # test-phantom images are bright, training ones dark: a content marker
    frames = np.clip(base + rng.integers(-10, 10, (n, HW, HW)), 0, 255).astype(np.uint8)
    frames[:, 4:6, :] = 255 if index == 0 else 90
    action = rng.integers(0, 5, n)
    if bad_action:
        action[0] = 7
    force = rng.normal(0.1, 0.02, k).astype(np.float32)
    mode = (rng.random(k) < 0.2).astype(np.int8)
    force[mode == 1] += 0.3
    return {"step_time_s": np.arange(n) * 0.25, "frames": frames, "action": action, "force_time_s": np.arange(k) / 90.0, "force": force,
            "force_mode": mode}


def write_tiny_store(path, bad_action: bool = False, failed: tuple[str, ...] = ()):
    rng = np.random.default_rng(0)
    with StoreWriter(path, ENDOVASCULAR_SCHEMA) as w:
        for index in (0, 1):
            for case, kind in (("I(a)", "medical"), ("II(a)", "designed_1"), ("III(b)", "medical")):
                for rep in range(2):
                    rid = f"{case}-{kind}-{index}-r{rep}".replace("(", "").replace(")", "")
                    meta = {"recording": rid, "phantom": f"{kind}-{index}", "phantom_kind": kind, "phantom_index": index, "case": case,
                            "style": "steady", "success": rid not in failed, "duration_s": 3.0}
                    w.add(rid, _recording(rng, index, bad_action=bad_action and index == 0 and rep == 0), meta)
    return path


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    return open_store(write_tiny_store(tmp_path_factory.mktemp("endo") / "endovascular_tiny.h5"))


def _fold(store, train_index=0):
    man = store.manifest
    return (sorted(man[man.phantom_index == train_index].recording_id), [], sorted(man[man.phantom_index != train_index].recording_id))


def _dm(store, **kw) -> EndovascularDataModule:
    train, val, test = _fold(store)
    kw.setdefault("augment", AugmentSpec(copies=15, flip_p=0.5, max_rotation_deg=15.0, noise_sd=6.0))
    dm = EndovascularDataModule(store, train, val, test, (HW, HW), force=ForceWindowSpec(50, 3, 1), seed=0, **kw)
    dm.setup()
    return dm


def test_transform_matches_numpy_flip_and_rotation():
    img = np.random.default_rng(1).integers(0, 255, (HW, HW)).astype(np.uint8)
    assert np.array_equal(transform(img, CopyParams(True, 0.0, 0), 0.0), img[:, ::-1])
    assert np.array_equal(transform(img, CopyParams(False, 90.0, 0), 0.0), np.rot90(img))  # cv2's +90 deg is counter-clockwise
    noisy = transform(img, CopyParams(False, 0.0, 5), 8.0).astype(float)
    assert 6.0 < np.std(noisy - img) < 10.0
    spec = AugmentSpec(copies=3)
    imgs = np.stack([img, img[::-1]])
    assert np.array_equal(pool_item(imgs, 3, spec, 0)[0], imgs[1]) and pool_item(imgs, 3, spec, 0)[1] == 1  # copy 0: the original
    assert copy_params(spec, 0, 1, 2) == copy_params(spec, 0, 1, 2)  # deterministic per (seed, source, copy)
    with pytest.raises(ValueError):
        AugmentSpec(copies=0)


def test_training_pool_is_15x_of_the_training_split_and_nothing_else_is_augmented(store):
    dm = _dm(store)
    n_train = sum(len(store.read(r, "action")) for r in dm.ids["train"])
    n_test = sum(len(store.read(r, "action")) for r in dm.ids["test"])
    assert len(dm.images["train"]) == 15 * n_train and len(dm.images["test"]) == n_test
    # test images come back exactly as stored (scaled to [0, 1]), in order
    batch = dm.images["test"].__getitems__(np.arange(n_test))
    stored = np.concatenate([store.read(r, "frames") for r in dm.ids["test"]]).astype(np.float32) / 255.0
    assert torch.allclose(batch["image"][:, 0], torch.from_numpy(stored))
    labels = np.concatenate([store.read(r, "action") for r in dm.ids["test"]])
    assert np.array_equal(batch["y"].numpy(), labels)


def test_no_augmented_copy_of_a_test_phantom_sample_is_in_training(store):
    dm = _dm(store)
    pool = dm.images["train"]
    items = pool.__getitems__(np.arange(len(pool)))
    test_phantoms = set(store.manifest.set_index("recording_id").loc[dm.ids["test"], "phantom"])
    # provenance: every pool item comes from a training recording of a training phantom
    sources = {dm.all_ids[i] for i in items["rec"].numpy()}
    assert sources <= set(dm.ids["train"])
    assert not set(store.manifest.set_index("recording_id").loc[sorted(sources), "phantom"]) & test_phantoms
    # content: every augmented copy of every test image (the same transforms, all 15 copies) is far from every pool item
    spec = dm.augment
    test_imgs = np.concatenate([store.read(r, "frames") for r in dm.ids["test"]])
    test_copies = np.stack([pool_item(test_imgs, i, spec, dm.seed)[0] for i in range(len(test_imgs) * spec.factor)]).astype(np.float32) / 255.0
    train_imgs = items["image"][:, 0].numpy().reshape(len(pool), -1)
    d = np.abs(train_imgs[:, None, :] - test_copies.reshape(len(test_copies), -1)[None]).mean(-1)
    assert d.min() > 0.2  # a leaked copy would be within the noise (about 0.03)
    # and a store fold that puts a test recording into training is caught by the same check
    leaky = EndovascularDataModule(store, dm.ids["train"] + dm.ids["test"][:1], [], dm.ids["test"], (HW, HW), spec, seed=0)
    leaky.setup()
    lp = leaky.images["train"].__getitems__(np.arange(len(leaky.images["train"])))["image"][:, 0].numpy().reshape(-1, HW * HW)
    assert np.abs(lp[:, None, :] - test_copies.reshape(len(test_copies), -1)[None]).mean(-1).min() < 0.05


def test_dagger_states_join_the_training_pool_only_and_no_test_phantom_state_enters_it(store):
    """DAgger's aggregate (``AggregatedActionData``): the training pool is 15x (training images +
    the labelled learner states), augmented like them; validation / test images are the parent's;
    every pool item comes from a training recording or a DAgger state, none is within the noise of
    any augmented copy of a test image; images of another size are refused."""
    from datasets.endovascular.datamodule import AggregatedActionData, Demonstration

    dm = _dm(store)
    rng = np.random.default_rng(5)
    def states(base: int, stripe: int, name: str) -> list[Demonstration]:   # learner states of a phantom like the training (dark) or test (bright) ones
        out = []
        for e in range(3):
            img = np.clip(base + rng.integers(-10, 10, (4, HW, HW)), 0, 255).astype(np.uint8)
            img[:, 4:6, :] = stripe
            out.append(Demonstration(f"{name}-e{e}", img, rng.integers(0, 5, 4), np.zeros(0, np.float32), np.zeros(0, np.int64)))
        return out

    extra = states(40, 255, "dagger-round_1")
    data = AggregatedActionData(dm, extra)
    pool = data.split("train")
    n_train = sum(len(store.read(r, "action")) for r in dm.action_ids["train"])
    assert len(pool) == 15 * (n_train + 12) and data.split("test") is dm.images["test"] and data.split("val") is dm.images["val"]
    items = pool.__getitems__(np.arange(len(pool)))
    names = dm.all_ids + [d.rid for d in extra]
    sources = {names[i] for i in items["rec"].numpy()}
    assert sources <= set(dm.ids["train"]) | {d.rid for d in extra} and {d.rid for d in extra} <= sources
    assert np.array_equal(np.sort(np.unique(pool.labels[-12:])), np.unique(np.concatenate([d.actions for d in extra])))
    test_imgs = np.concatenate([store.read(r, "frames") for r in dm.ids["test"]])
    test_copies = np.stack([pool_item(test_imgs, i, dm.augment, dm.seed)[0] for i in range(len(test_imgs) * dm.augment.factor)])
    def distance(items) -> float:   # the smallest mean absolute difference of a pool item to an augmented test image
        flat = items["image"][:, 0].numpy().reshape(len(items["image"]), -1)
        return float(np.abs(flat[:, None, :] - (test_copies.astype(np.float32) / 255.0).reshape(len(test_copies), -1)[None]).mean(-1).min())

    assert distance(items) > 0.2
    leaky = AggregatedActionData(dm, states(200, 90, "dagger-leak")).split("train")   # states from a test phantom are caught
    assert distance(leaky.__getitems__(np.arange(len(leaky) - 15 * 12, len(leaky)))) < 0.1
    bad = AggregatedActionData(dm, [Demonstration("dagger-x", np.zeros((2, HW + 1, HW), np.uint8), np.zeros(2, np.int64), np.zeros(0), np.zeros(0))])
    with pytest.raises(ValueError, match="dagger-x"):
        bad.split("train")


def test_failed_demonstrations_train_the_force_recogniser_but_not_the_action_network(tmp_path):
    failed = "IIa-designed_1-0-r1"
    st = open_store(write_tiny_store(tmp_path / "failed.h5", failed=(failed,)))
    dm = _dm(st)
    assert failed in dm.ids["train"]
    image_sources = {dm.all_ids[i] for i in dm.images["train"].__getitems__(np.arange(len(dm.images["train"])))["rec"].numpy()}
    assert image_sources == set(dm.ids["train"]) - {failed}
    assert len(dm.images["train"]) == 15 * sum(len(st.read(r, "action")) for r in dm.ids["train"] if r != failed)
    window_sources = {dm.all_ids[i] for i in dm.windows["train"].__getitems__(np.arange(len(dm.windows["train"])))["rec"].numpy()}
    assert failed in window_sources
    everything = _dm(st, action_successful_only=False)
    assert len(everything.images["train"]) == 15 * sum(len(st.read(r, "action")) for r in dm.ids["train"])


def test_force_windows_are_the_last_50_samples_and_the_current_mode(store):
    dm = _dm(store)
    d = dm.windows["test"]
    b = d.__getitems__(np.arange(len(d)))
    rid0 = dm.ids["test"][0]
    force, mode = store.read(rid0, "force"), store.read(rid0, "force_mode")
    first = b["rec"].numpy() == dm.all_ids.index(rid0)
    steps = b["step"].numpy()[first]
    assert steps[0] == 49 and np.all(np.diff(steps) == 1) and steps[-1] == len(force) - 1  # eval_step 1, full windows only
    for j in (0, 7, len(steps) - 1):
        t = steps[j]
        assert np.allclose(b["window"].numpy()[first][j], force[t - 49:t + 1])
        assert b["y"].numpy()[first][j] == mode[t]
    tr = dm.windows["train"].__getitems__(np.arange(len(dm.windows["train"])))
    assert np.all(np.diff(tr["step"].numpy()[:10]) == 3)  # train_step 3
    w = dm.force_class_weight()
    y = dm.windows["train"].labels
    assert w == pytest.approx([len(y) / (2 * (y == 0).sum()), len(y) / (2 * (y == 1).sum())])


def test_action_class_weights_match_sklearn_balanced(store):
    from sklearn.utils.class_weight import compute_class_weight

    dm = _dm(store)
    y = dm.images["train"].labels
    present = np.unique(y)
    ref = dict(zip(present, compute_class_weight("balanced", classes=present, y=y) * len(present) / dm.n_actions, strict=True))  # sklearn: n / (k n_c)
    w = dm.action_class_weight("balanced")
    assert len(w) == dm.n_actions
    assert [w[a] for a in present] == pytest.approx([ref[a] for a in present])
    assert all(w[a] == 1.0 for a in range(dm.n_actions) if a not in present)
    assert dm.action_class_weight("sqrt") == pytest.approx(np.sqrt(w))
    assert dm.action_class_weight("none") == [1.0] * dm.n_actions
    with pytest.raises(ValueError, match="class_weight"):
        dm.action_class_weight("inverse")


def test_training_data_chosen_by_case(store):
    man = store.manifest
    ids = list(man.recording_id)
    assert set(man.set_index("recording_id").loc[select_cases(man, ids, ["I"]), "case"]) == {"I(a)"}
    assert set(man.set_index("recording_id").loc[select_cases(man, ids, ["II", "III(b)"]), "case"]) == {"II(a)", "III(b)"}
    dm = _dm(store, train_cases=["II"])
    assert dm.ids["train"] and all("II" in r and "III" not in r for r in dm.ids["train"])
    assert len(dm.ids["test"]) == 6  # the held-out phantom's recordings are all kept
    with pytest.raises(ValueError, match="no training demonstration of cases"):
        _dm(store, train_cases=["IV"])


def test_bad_label_names_file_recording_and_field(tmp_path):
    s = open_store(write_tiny_store(tmp_path / "bad.h5", bad_action=True))
    with pytest.raises(DataValidationError, match="action labels outside 0..4") as err:
        _dm(s)
    msg = str(err.value)
    assert "bad.h5" in msg and "-medical-0-r0'" in msg and "field 'action'" in msg


def test_evaluate_fold_metrics_match_sklearn_on_saved_predictions(store, tmp_path):
    from pipelines.families.endovascular.adapter import FAMILY, ThresholdFoldEstimator
    from pipelines.stages import StageOutputs

    dm = _dm(store)
    family = FAMILY()
    rng = np.random.default_rng(2)
    outputs = StageOutputs()
    acts = dm.images["test"].__getitems__(np.arange(len(dm.images["test"])))
    pred = np.where(rng.random(len(acts["y"])) < 0.6, acts["y"].numpy(), rng.integers(0, 5, len(acts["y"])))
    outputs.predictions["action"] = [{"pred": torch.from_numpy(pred), "y": acts["y"], "rec": acts["rec"], "step": acts["step"]}]
    outputs.models["action"] = None
    est = ThresholdFoldEstimator()
    est.fit_fold(dm.force)
    outputs.predictions["force_threshold"] = est.predict_fold(dm.force)
    outputs.models["force_threshold"] = est
    cfg = OmegaConf.create({"name": "tiny", "evaluation": {"n_plots": 1}, "model": {"action": {"n_actions": 5}}})
    evaluation = family.evaluate_fold(cfg, dm, outputs, tmp_path)
    metrics, paths = evaluation.metrics, write_evaluation_tables(evaluation, tmp_path) + evaluation.plots
    assert [p.name for p in paths[:2]] == ["action_predictions.csv", "force_threshold_predictions.csv"]
    a = pd.read_csv(tmp_path / "action_predictions.csv")
    assert metrics["action.accuracy"] == pytest.approx(accuracy_score(a.y, a.pred))
    assert metrics["action.balanced_accuracy"] == pytest.approx(balanced_accuracy_score(a.y, a.pred))
    maj = int(np.bincount(dm.images["train"].labels, minlength=5).argmax())
    assert metrics["majority.accuracy"] == pytest.approx(float((a.y == maj).mean()))
    f = pd.read_csv(tmp_path / "force_threshold_predictions.csv")
    assert metrics["threshold.balanced_accuracy"] == pytest.approx(balanced_accuracy_score(f.y, f.pred))
    assert metrics["threshold.balanced_accuracy"] > 0.9  # the toy abnormal mode is a force step
    assert set(f.recording_id) == set(dm.ids["test"])
    assert any(p.name == "action_confusion.png" for p in paths)
    assert family.stage_metrics("force_threshold", metrics) == {k: v for k, v in metrics.items() if k.startswith("threshold.")}


@pytest.mark.slow
def test_smoke_chain_trains_runs_the_navigation_study_and_writes_the_tables(tmp_path, caplog):
    """simulate -> train.py (four training data, two stages + the threshold) -> evaluate.py
    mode=navigation -> mode=tables at size=smoke, all under tmp_path; the study's summary is
    recomputed from its saved episodes. The command lines first; the later evaluations (tables, a
    refused navigation, the case-data study's) run evaluate.py's body in this process."""
    import json
    import logging
    import os
    import subprocess
    import sys

    from tests.conftest import ROOT, evaluate_in_process

    common = [f"paths.root={tmp_path}", f"tracking.uri=sqlite:///{tmp_path}/mlflow.db", f"tracking.artifact_location={tmp_path}/mlartifacts",
              f"hydra.run.dir={tmp_path}/outputs", "size=smoke"]
    env = dict(os.environ, PYTHONPATH=str(ROOT), OMP_NUM_THREADS="1")

    def run(*args: str, base: list[str] = common) -> None:
        proc = subprocess.run([sys.executable, *args, *base], cwd=ROOT, env=env, capture_output=True, text=True, timeout=900)
        assert proc.returncode == 0, proc.stderr[-4000:]

    def evaluate(*args: str, base: list[str] = common) -> None:
        evaluate_in_process([*args, *base])

    run("train.py", "experiment=endovascular_table1", "trainer.max_epochs=1", "trainer.enable_progress_bar=false")
    for folder in [tmp_path / "checkpoints/endovascular/endovascular_table1/multi/holdout"]:
        assert (folder / "action/best.ckpt").exists() and (folder / "force/best.ckpt").exists() and (folder / "force_threshold/best.json").exists()
    run("evaluate.py", "dataset=endovascular", "mode=dagger", "progress=false", "dagger.train_overrides=['trainer.max_epochs=1']")
    assert (tmp_path / "checkpoints/endovascular_dagger/multi/holdout/action/best.ckpt").exists()
    assert (tmp_path / "reports/endovascular_dagger/dagger_curve.md").exists() and (tmp_path / "reports/endovascular_dagger/dagger_curve.png").exists()
    # the rollouts ran on training phantoms only: none of the fold's validation or test phantoms
    folds = {f["name"]: f for f in json.loads((tmp_path / "reports/endovascular/endovascular_table1/folds.json").read_text())}
    manifest = pd.read_csv(tmp_path / "data/endovascular_smoke.manifest.csv")
    held = set(manifest[manifest.recording_id.isin(folds["multi/holdout"]["test"] + folds["multi/holdout"]["val"])].phantom)
    with np.load(tmp_path / "checkpoints/endovascular_dagger/multi/holdout/rounds/round_1/states.npz") as z:
        visited = {str(p).removesuffix("p") for p in z["phantom"]}
        assert len(z["labels"]) == len(z["images"]) > 0
    assert visited and not visited & {str(p).removesuffix("p") for p in held}
    run("evaluate.py", "dataset=endovascular", "mode=navigation", "progress=false")
    out = tmp_path / "reports/endovascular_navigation"
    episodes = pd.read_csv(out / "episodes.csv")
    summary = json.loads((tmp_path / "reports/metrics/endovascular_navigation.json").read_text())
    for cond, rows in episodes.groupby("condition"):
        rows = rows[rows.applicable]
        key = cond.replace("(", "_").replace(")", "")
        assert summary[f"success_rate.{key}"] == pytest.approx(rows.success.mean())
        assert summary[f"n_episodes.{key}"] == len(rows)
    assert (out / "table1.md").exists() and (out / "case3.md").exists() and (out / "recoveries.md").exists()
    assert (out / "fig9_trajectories.png").exists() and (out / "fig10_force.png").exists() and (out / "case3_operating_times.png").exists()
    evaluate("dataset=endovascular", "mode=tables")
    assert (tmp_path / "reports/endovascular_tables/endovascular_table1/offline_accuracy.md").exists()
    assert (tmp_path / "reports/endovascular_tables/navigation/table1.md").exists()
    # networks that trained on the test phantoms are refused: the holdout fold holds out phantom index 0, not 1
    with caplog.at_level(logging.ERROR), pytest.raises(SystemExit) as refused:
        evaluate("dataset=endovascular", "mode=navigation", "progress=false", "navigation.test_index=1")
    assert refused.value.code == 1 and "trained on the test phantoms" in caplog.text
    # the case-data study (studies/dvc.yaml): each case group's own networks beside multi-data, in the same closed loop
    study = [f"paths.root={tmp_path}/study", f"paths.data_dir={tmp_path}/data", *common[1:]]
    run("train.py", "experiment=endovascular_case_data", "trainer.max_epochs=1", "trainer.enable_progress_bar=false", base=study)
    for variant in ("case_I", "case_II", "multi"):
        assert (tmp_path / "study/checkpoints/endovascular/endovascular_case_data" / variant / "holdout/action/best.ckpt").exists()
    evaluate("dataset=endovascular", "mode=navigation", "progress=false", "name=case_data_navigation",
             "navigation.experiment=endovascular_case_data", "navigation.conditions=[cnn_case,cnn_multi,cnn_multi_threshold]", base=study)
    case_episodes = pd.read_csv(tmp_path / "study/reports/case_data_navigation/episodes.csv")
    assert set(case_episodes.condition) == {"cnn_case", "cnn_multi", "cnn_multi_threshold"}
    assert "Case I data" in (tmp_path / "study/reports/case_data_navigation/table1.md").read_text()
