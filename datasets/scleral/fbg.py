"""FBG force-sensing tool model: Eq. 5-7 of the scleral early-warning paper.

Units: wavelength shifts in pm, forces in mN, distances in mm, so the calibration matrices K_I,
K_II are in pm / (mN mm). Shapes: shifts (T, 2, 3) = (time, segment I/II, fibre 1-3); forces (T, 2)
= (Fx, Fy); distances from the sclerotomy port to each segment's FBG centre (T, 2).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# The paper's calibration matrices (Section III-A-2), rows = fibres 1-3, columns = (Mx, My).
K_I_PAPER = np.array([[0.1223, -0.2994], [-0.2960, 0.0518], [0.1736, 0.2475]])
K_II_PAPER = np.array([[0.1171, -0.2955], [-0.2889, 0.0551], [0.1718, 0.2404]])


@dataclass(frozen=True)
class FBGCalibration:
    """Calibration of the two-segment tool: K_I, K_II (3 x 2) and segment spacing delta_l (mm)."""

    k_one: np.ndarray = field(default_factory=lambda: K_I_PAPER.copy())
    k_two: np.ndarray = field(default_factory=lambda: K_II_PAPER.copy())
    delta_l_mm: float = 4.0

    @classmethod
    def from_config(cls, cfg) -> "FBGCalibration":
        return cls(np.asarray(cfg["k_one"], float), np.asarray(cfg["k_two"], float), float(cfg["delta_l_mm"]))


def remove_common_mode(shifts: np.ndarray) -> np.ndarray:
    """Eq. 5: subtract each segment's mean over its three fibres (temperature, common strain)."""
    shifts = np.asarray(shifts, dtype=float)
    return shifts - shifts.mean(axis=-1, keepdims=True)


def forward_shifts(force_mN: np.ndarray, dist_mm: np.ndarray, cal: FBGCalibration) -> np.ndarray:
    """Eq. 6: strain readings dS_i = K_i F d_i of both segments, (T, 2) force -> (T, 2, 3) pm."""
    force = np.atleast_2d(force_mN)
    dist = np.broadcast_to(np.atleast_2d(dist_mm), (force.shape[0], 2))
    s_one = (force * dist[:, :1]) @ cal.k_one.T
    s_two = (force * dist[:, 1:2]) @ cal.k_two.T
    return np.stack([s_one, s_two], axis=1)


def force_from_shifts(shifts_pm: np.ndarray, cal: FBGCalibration) -> np.ndarray:
    """Eq. 5 then Eq. 7: F = (K_II^+ dS_II - K_I^+ dS_I) / delta_l, (T, 2, 3) pm -> (T, 2) mN."""
    ds = remove_common_mode(shifts_pm)
    m_one = ds[..., 0, :] @ np.linalg.pinv(cal.k_one).T
    m_two = ds[..., 1, :] @ np.linalg.pinv(cal.k_two).T
    return (m_two - m_one) / cal.delta_l_mm


def calibration_validation(
    cal: FBGCalibration,
    seed: int = 0,
    n_points: int = 200,
    max_force_mN: float = 250.0,
    noise_pm: float = 1.85,
    port_to_segment_one_mm: float = 15.0,
    thermal_pm_per_degc: float = 10.0,
    fibre_thermal_mismatch: float = 0.02,
) -> dict:
    """Simulate the paper's scale validation: known loads, computed force, RMSE in mN.

    Loads of random direction and magnitude in [0, max_force] are applied at the port; wavelengths
    follow Eq. 6 plus a common temperature offset (with a small per-fibre sensitivity mismatch that
    Eq. 5 cannot remove) and white noise of ``noise_pm``; Eq. 5-7 recover the force.
    """
    rng = np.random.default_rng(seed)
    mag = rng.uniform(0, max_force_mN, n_points)
    ang = rng.uniform(0, 2 * np.pi, n_points)
    force = np.stack([mag * np.cos(ang), mag * np.sin(ang)], axis=1)
    d_one = port_to_segment_one_mm + rng.uniform(0, 5, n_points)
    dist = np.stack([d_one, d_one + cal.delta_l_mm], axis=1)
    shifts = forward_shifts(force, dist, cal)
    temp = rng.normal(0, 1.0, (n_points, 1, 1)) * thermal_pm_per_degc
    mismatch = 1 + fibre_thermal_mismatch * rng.standard_normal((1, 2, 3))
    shifts = shifts + temp * mismatch + rng.normal(0, noise_pm, shifts.shape)
    est = force_from_shifts(shifts, cal)
    err = est - force
    return {
        "rmse_mN": float(np.sqrt(np.mean(np.sum(err**2, axis=1)))),
        "rmse_x_mN": float(np.sqrt(np.mean(err[:, 0] ** 2))),
        "rmse_y_mN": float(np.sqrt(np.mean(err[:, 1] ** 2))),
        "max_abs_err_mN": float(np.abs(err).max()),
        "n_points": n_points,
        "applied_mN": np.linalg.norm(force, axis=1),
        "computed_mN": np.linalg.norm(est, axis=1),
    }
