"""Sensors of the palpation recordings: the two 9-axis IMUs on the instrument shafts (ICM-20948
like, 500 Hz), the three-axis force sensor under the tissue (ATI Mini40 like, 1 kHz) and the
endoscope's left channel (30 Hz)."""

from __future__ import annotations

import math

import numpy as np

from datasets.palpation.scene import TROCARS_MM, Viewing, shaft_directions
from datasets.palpation.tissue import DISK_RADIUS_MM, TissueField, contact_force_N, indentation_surface, tissue_texture

GRAVITY = np.array([0.0, 0.0, -9.81])        # m/s^2
MAGNETIC_FIELD_UT = np.array([21.0, 2.0, -43.0])
IMU_OUTSIDE_MM = 160.0                         # IMU bracket distance outside the trocar, along the shaft


def _body_frames(s: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotation matrices whose columns are the IMU axes (x across, y, z along the shaft)."""
    ref = np.array([0.0, 1.0, 0.0])
    x = np.cross(ref, s)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(s, x)
    return np.stack([x, y, s], axis=2)


def imu_readings(tip_mm: np.ndarray, side: str, rate_hz: float, rng: np.random.Generator) -> np.ndarray:
    """(T, 9) accelerometer (m/s^2), gyroscope (rad/s), magnetometer (uT) in the body frame of the
    IMU on the shaft outside the body. The accelerometer measures the specific force of its own
    motion: the second derivative of its position (the shaft pivoting about the trocar) less gravity,
    plus white noise; nothing of the contact force enters (the force sensor is under the tissue)."""
    s = shaft_directions(tip_mm, side)
    p = (TROCARS_MM[side] - IMU_OUTSIDE_MM * s) / 1000.0  # m
    dt = 1.0 / rate_hz
    acc_world = np.gradient(np.gradient(p, dt, axis=0), dt, axis=0)
    omega_world = np.cross(s, np.gradient(s, dt, axis=0))
    R = _body_frames(s)
    Rt = np.transpose(R, (0, 2, 1))
    acc = np.einsum("tij,tj->ti", Rt, acc_world - GRAVITY)
    gyro = np.einsum("tij,tj->ti", Rt, omega_world)
    mag = np.einsum("tij,tj->ti", Rt, np.broadcast_to(MAGNETIC_FIELD_UT, acc.shape))
    acc += rng.normal(0, 0.03, acc.shape)
    gyro += rng.normal(0, 0.004, gyro.shape) + rng.normal(0, 0.01, 3)
    mag += rng.normal(0, 0.6, mag.shape)
    return np.concatenate([acc, gyro, mag], axis=1).astype(np.float32)


def contact_forces(tips: dict[str, np.ndarray], field: TissueField, rate_hz: float, rng: np.random.Generator) -> np.ndarray:
    """(T, 3) Fx, Fy, Fz (N) measured under the tissue: each instrument's normal indentation force
    from the local modulus, plus shear from the shaft's inclination and friction while sliding."""
    dt = 1.0 / rate_hz
    total = np.zeros((len(next(iter(tips.values()))), 3))
    for side, tip in tips.items():
        depth = np.maximum(0.0, -tip[:, 2])
        rate = np.gradient(depth, dt)
        inside = np.hypot(tip[:, 0], tip[:, 1]) <= DISK_RADIUS_MM
        moduli = np.array([field.modulus(u, v) for u, v in tip[:, :2][:: max(1, int(rate_hz // 100))]])
        moduli = np.repeat(moduli, max(1, int(rate_hz // 100)))[: len(tip)]
        fz = np.array([contact_force_N(e, d, r) for e, d, r in zip(moduli, depth, rate, strict=True)]) * inside
        s = shaft_directions(tip, side)
        incl = s[:, :2] / np.maximum(1e-6, -s[:, 2:3])  # horizontal push per unit of vertical push
        vel = np.gradient(tip[:, :2], dt, axis=0)
        speed = np.linalg.norm(vel, axis=1, keepdims=True)
        friction = 0.08 * vel / np.maximum(speed, 1.0)
        total[:, 2] += fz
        total[:, :2] += fz[:, None] * (0.12 * incl + friction)
    total += rng.normal(0, 0.02, total.shape)
    return total.astype(np.float32)


def render_frames(tips: dict[str, np.ndarray], field: TissueField, size: int, rng: np.random.Generator,
                  viewing: Viewing | None = None) -> np.ndarray:
    """(T, size, size, 3) uint8 top views rendered from the geometry: the tissue's albedo (its colour
    and texture, placed as ``viewing`` says) shaded by the surface normal under the recording's light
    (Lambert with an ambient share; the flat surface has shading 1), so a dimple shows as a bright
    and a dark flank whose contrast grows non-linearly with its depth and depends on the light's
    direction, its size in pixels on the camera distance; each instrument's shaft and tip, the tip's
    shadow along the light (its offset shows the height above the tissue), the recording's
    illumination gain and white balance, flicker and sensor noise."""
    viewing = viewing or Viewing()
    spec = field.spec
    view_mm = viewing.view_half_width_mm()
    g = np.linspace(-view_mm, view_mm, size)
    uu, vv = np.meshgrid(g, -g)
    r = np.hypot(uu, vv)
    texture = tissue_texture(spec, uu, vv, viewing.texture_offset_mm, viewing.texture_rotation_rad)
    albedo = np.where(r[..., None] <= DISK_RADIUS_MM, np.array(spec.colour) * texture[..., None], np.array([0.62, 0.45, 0.47]))
    vignette = (1.0 - 0.25 * (r / (view_mm * 1.42)) ** 2)[..., None]
    camera = viewing.gain * np.array(viewing.white_balance)  # illumination and white balance, per channel
    light = viewing.light
    shadow_shift = light[:2] / max(light[2], 1e-3)  # mm of shadow offset per mm of tip height
    T = len(next(iter(tips.values())))
    frames = np.empty((T, size, size, 3), dtype=np.uint8)
    for i in range(T):
        hu = np.zeros_like(uu)
        hv = np.zeros_like(uu)
        shade = np.ones_like(uu)
        for tip in tips.values():
            u, v, z = tip[i]
            if z < 0:
                _, su, sv = indentation_surface(uu - u, vv - v, -z)
                hu += su
                hv += sv
            else:  # the tip's shadow on the surface, displaced along the light by its height
                cu, cv = u - shadow_shift[0] * z, v - shadow_shift[1] * z
                shade *= 1.0 - 0.35 * np.exp(-((uu - cu) ** 2 + (vv - cv) ** 2) / (2 * 3.5**2))
        # Lambert: n = (-dh/du, -dh/dv, 1) / |.|, relative to the flat surface's n . l = l_z
        lambert = np.clip((-hu * light[0] - hv * light[1] + light[2]) / np.sqrt(1.0 + hu**2 + hv**2), 0.0, None) / light[2]
        img = albedo * vignette * ((viewing.ambient + (1.0 - viewing.ambient) * lambert) * shade)[..., None]
        for side, tip in tips.items():
            u, v, z = tip[i]
            # the shaft: from the trocar's projection to the tip
            tu, tv = TROCARS_MM[side][0], TROCARS_MM[side][1]
            du, dv = u - tu, v - tv
            L = math.hypot(du, dv) + 1e-9
            along = ((uu - tu) * du + (vv - tv) * dv) / L
            across = np.abs((uu - tu) * dv - (vv - tv) * du) / L
            width = 4.0 + 0.03 * max(z, 0.0)
            shaft = (along > 0) & (along < L) & (across < width)
            img[shaft] = np.array([0.35, 0.36, 0.38]) * (0.9 + 0.1 * along[shaft][:, None] / L)
            tipmask = (uu - u) ** 2 + (vv - v) ** 2 < (4.5 + 0.05 * max(z, 0.0)) ** 2
            img[tipmask] = np.array([0.72, 0.73, 0.75])
        img = img * camera * (1.0 + 0.03 * rng.normal())
        img += rng.normal(0, 0.015, img.shape)
        frames[i] = np.clip(img * 255.0, 0, 255).astype(np.uint8)
    return frames
