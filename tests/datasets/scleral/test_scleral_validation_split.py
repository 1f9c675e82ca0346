"""The scleral validation split holds trials of both kinds at every size: stratified on the manifest's
``peak_force_mN`` against the unsafe level, so the F1, the AUROC and the tuned cut are defined."""

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from datasets.scleral.generate import simulate_from_config
from datasets.store.reader import open_store
from models.scleral.warning_module import WarningModule
from pipelines.protocols import build_folds
from tests.conftest import compose_cfg


def test_the_manifest_peak_is_the_largest_force_magnitude(smoke_store):
    store = open_store(smoke_store)
    peak = store.manifest.set_index("recording_id")["peak_force_mN"]
    for rid in store.recording_ids:
        f = store.read(rid, "force")
        np.testing.assert_allclose(peak[rid], np.linalg.norm(f.astype(np.float64), axis=1).max(), rtol=1e-6)


@pytest.mark.slow
def test_the_smoke_validation_split_holds_a_trial_above_and_one_below_the_unsafe_level(tmp_path):
    cfg = compose_cfg("train", ["experiment=scleral_lstm_h500", "size=smoke", f"dataset.store={tmp_path}/smoke.h5"])
    assert cfg.protocol.val_stratify_col == "peak_force_mN>160"
    manifest = open_store(simulate_from_config(cfg, progress=False)).manifest
    peak = manifest.set_index("recording_id")["peak_force_mN"]
    u0 = manifest.loc[manifest.user == "U0", "peak_force_mN"]
    assert (u0 <= 160).any() and (u0 > 160).any()
    (fold,) = build_folds(manifest, OmegaConf.to_container(cfg.protocol, resolve=True), int(cfg.seed))
    val = peak[list(fold.val)]
    assert (val > 160).any() and (val <= 160).any(), dict(val)


class _Val:
    def __init__(self, ys):
        self.ys = ys

    def val_dataloader(self):
        return [{"y": torch.tensor(y, dtype=torch.float32)} for y in self.ys]


def test_a_validation_split_without_a_dangerous_window_cannot_select_the_model():
    usable = WarningModule.validation_usable
    assert usable(None, _Val([[0, 0, 1], [0]]))
    assert not usable(None, _Val([[0, 0], [0]]))
    assert not usable(None, _Val([]))
