"""Phantom tissue disks of the palpation paper (Table I): 11 cm diameter, 2 cm thick silicone foam on
a rigid plate, with a Young's modulus that varies across the surface, and their own colour and
texture. Units: mm, kPa, N."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

DISK_RADIUS_MM = 55.0
THICKNESS_MM = 20.0
ROD_AREA_MM2 = math.pi * 5.5**2  # the 11 mm flat-bottomed rod of Eq. 1 (about the instrument's contact)


@dataclass(frozen=True)
class TissueSpec:
    """Young's modulus statistics over the surface (kPa) and appearance (RGB in [0, 1])."""

    name: str
    e_min: float
    e_max: float
    e_mean: float
    e_sd: float
    colour: tuple[float, float, float]
    texture_scale_mm: float
    texture_amplitude: float
    seed: int


# Table I of the paper: ranges, means and SDs at five locations; the foams differ in colour and texture.
TISSUES: dict[str, TissueSpec] = {
    "T270": TissueSpec("T270", 189, 297, 267, 43, (0.86, 0.62, 0.55), 6.0, 0.10, 270),
    "T250": TissueSpec("T250", 205, 274, 250, 26, (0.80, 0.55, 0.52), 9.0, 0.08, 250),
    "T150": TissueSpec("T150", 64, 294, 147, 81, (0.90, 0.74, 0.62), 4.0, 0.14, 150),
    "T120": TissueSpec("T120", 40, 186, 122, 51, (0.93, 0.80, 0.70), 12.0, 0.12, 120),
}


@dataclass(frozen=True)
class TissueField:
    """A tissue's modulus map on a grid over the disk: ``modulus(u, v)`` in kPa at (u, v) in mm."""

    spec: TissueSpec
    grid_mm: np.ndarray      # (G,) coordinates of the grid, -R..R
    modulus_kpa: np.ndarray  # (G, G), indexed [v, u]

    def modulus(self, u: float, v: float) -> float:
        g = self.grid_mm
        step = g[1] - g[0]
        i = min(len(g) - 1, max(0, int(round((v - g[0]) / step))))
        j = min(len(g) - 1, max(0, int(round((u - g[0]) / step))))
        return float(self.modulus_kpa[i, j])

    @property
    def mean_kpa(self) -> float:
        """The average modulus measured on the sample (the network's input), as the paper's Table I."""
        return float(self.spec.e_mean)


@lru_cache(maxsize=8)
def tissue_field(name: str, grid: int = 56) -> TissueField:
    """The (deterministic) modulus map of a tissue: a smooth random field with the Table I mean and
    SD inside the disk, clipped to the Table I range."""
    spec = TISSUES[name]
    rng = np.random.default_rng(spec.seed)
    g = np.linspace(-DISK_RADIUS_MM, DISK_RADIUS_MM, grid)
    uu, vv = np.meshgrid(g, g)
    field = np.zeros_like(uu)
    for _ in range(10):
        cu, cv = rng.uniform(-DISK_RADIUS_MM, DISK_RADIUS_MM, 2)
        width = rng.uniform(12, 30)
        field += rng.normal() * np.exp(-((uu - cu) ** 2 + (vv - cv) ** 2) / (2 * width**2))
    inside = uu**2 + vv**2 <= DISK_RADIUS_MM**2
    f = (field - field[inside].mean()) / max(field[inside].std(), 1e-9)
    modulus = np.clip(spec.e_mean + spec.e_sd * f, spec.e_min, spec.e_max)
    return TissueField(spec, g, modulus)


def tissue_texture(spec: TissueSpec, uu: np.ndarray, vv: np.ndarray, offset_mm: tuple[float, float] = (0.0, 0.0),
                   rotation_rad: float = 0.0) -> np.ndarray:
    """Relative albedo (1 +- ``texture_amplitude``) of the foam's texture at (uu, vv) mm: a sum of
    plane waves of the tissue's scale (fixed per tissue), seen shifted by ``offset_mm`` and rotated by
    ``rotation_rad`` (where the disk lies and how it is turned differs between recordings)."""
    c, s = math.cos(rotation_rad), math.sin(rotation_rad)
    u = c * (uu - offset_mm[0]) + s * (vv - offset_mm[1])
    v = -s * (uu - offset_mm[0]) + c * (vv - offset_mm[1])
    tex_rng = np.random.default_rng(spec.seed + 1)
    texture = np.zeros_like(uu, dtype=float)
    for _ in range(6):
        k = tex_rng.normal(0, 1, 2) / spec.texture_scale_mm
        texture += np.sin(u * k[0] + v * k[1] + tex_rng.uniform(0, 6.3))
    return 1.0 + spec.texture_amplitude * texture / 3.0


def indentation_surface(du_mm: np.ndarray, dv_mm: np.ndarray, depth_mm: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The foam's surface around a tip pressed ``depth_mm`` deep, at offsets (du, dv) mm from the
    tip's axis: height h (mm, negative below the rest surface) and its slopes dh/du, dh/dv. A smooth
    bowl whose width grows with the depth (the foam around the 11 mm rod is drawn down with it):
    h = -depth exp(-r^2 / (2 sigma^2)), sigma = 4.5 + 0.35 depth mm."""
    if depth_mm <= 0.0:
        zero = np.zeros_like(du_mm, dtype=float)
        return zero, zero, zero
    sigma = 4.5 + 0.35 * depth_mm
    h = -depth_mm * np.exp(-(du_mm**2 + dv_mm**2) / (2.0 * sigma**2))
    return h, -h * du_mm / sigma**2, -h * dv_mm / sigma**2


def contact_force_N(modulus_kpa: float, depth_mm: float, depth_rate_mm_s: float = 0.0, damping: float = 0.004) -> float:
    """Normal force of the flat instrument tip indenting the foam (Eq. 1 solved for F, with a
    stiffening term at large strain and foam damping)."""
    if depth_mm <= 0.0:
        return 0.0
    strain = depth_mm / THICKNESS_MM
    f = modulus_kpa * 1e3 * ROD_AREA_MM2 * 1e-6 * strain * (1.0 + 0.8 * strain)
    return max(0.0, f * (1.0 + damping * depth_rate_mm_s))
