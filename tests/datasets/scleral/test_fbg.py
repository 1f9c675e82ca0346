"""Eq. 5-7 of the FBG tool against independent computations."""

import numpy as np
import pytest

from datasets.scleral.fbg import (
    K_I_PAPER,
    K_II_PAPER,
    FBGCalibration,
    calibration_validation,
    force_from_shifts,
    forward_shifts,
    remove_common_mode,
)


def test_paper_matrices_transcribed():
    assert K_I_PAPER.shape == K_II_PAPER.shape == (3, 2)
    assert K_I_PAPER[1, 0] == pytest.approx(-0.2960) and K_II_PAPER[2, 1] == pytest.approx(0.2404)


def test_recovers_known_force_from_synthetic_wavelengths():
    cal = FBGCalibration()
    rng = np.random.default_rng(1)
    force = rng.uniform(-200, 200, (50, 2))
    d_one = rng.uniform(5, 20, 50)
    dist = np.stack([d_one, d_one + cal.delta_l_mm], axis=1)
    # Eq. 6 by hand: dS_i = K_i (F d_i), plus a temperature shift common to each segment's fibres
    shifts = np.stack([(force * dist[:, i : i + 1]) @ (K_I_PAPER if i == 0 else K_II_PAPER).T for i in range(2)], axis=1)
    shifts = shifts + rng.normal(0, 30, (50, 2, 1))
    est = force_from_shifts(shifts, cal)
    # Independent inverse: least squares of M_i from the common-mode-free readings
    centre = np.eye(3) - 1 / 3
    ref = []
    for k in range(50):
        m = [np.linalg.lstsq(centre @ K, centre @ shifts[k, i], rcond=None)[0] for i, K in enumerate((K_I_PAPER, K_II_PAPER))]
        ref.append((m[1] - m[0]) / cal.delta_l_mm)
    np.testing.assert_allclose(est, np.array(ref), atol=0.3)  # the paper's K columns sum to 1e-4, not 0
    np.testing.assert_allclose(est, force, atol=0.5)
    np.testing.assert_allclose(remove_common_mode(forward_shifts(force, dist, cal)), remove_common_mode(shifts), atol=1e-9)


def test_common_mode_removal_zeroes_the_segment_mean():
    x = np.random.default_rng(0).normal(size=(10, 2, 3))
    np.testing.assert_allclose(remove_common_mode(x).sum(-1), 0, atol=1e-12)
    np.testing.assert_allclose(remove_common_mode(x + 5.0), remove_common_mode(x), atol=1e-12)


def test_calibration_validation_rmse_is_in_the_papers_range():
    rep = calibration_validation(FBGCalibration(), seed=0)
    assert 1.5 < rep["rmse_mN"] < 3.5  # paper: 2.3 mN
    noiseless = calibration_validation(FBGCalibration(), seed=0, noise_pm=0.0, fibre_thermal_mismatch=0.0)
    assert noiseless["rmse_mN"] < 0.2
