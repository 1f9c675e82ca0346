"""Instrument motion of the palpation recordings: two da Vinci needle drivers pivoting about their
trocars, moved by an operator who presses one of them repeatedly on the tissue (right-hand,
left-hand) or both alternately (bimanual). Units: mm, s; world frame: tissue surface z = 0, disk
centre at the origin, x to the right, z up.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from core.errors import UnknownNameError

TROCARS_MM = {"left": np.array([-95.0, -20.0, 130.0]), "right": np.array([95.0, -20.0, 130.0])}
REST_MM = {"left": np.array([-35.0, -30.0, 25.0]), "right": np.array([35.0, -30.0, 25.0])}
TASKS = ("right", "left", "bimanual")


@dataclass(frozen=True)
class OperatorStyle:
    """How one lay operator palpates: press depth range (mm), descent speed (mm/s), hold (s),
    pause between presses (s), spread of the palpated locations (mm), hand tremor (mm)."""

    name: str
    depth_mm: tuple[float, float]
    speed_mm_s: tuple[float, float]
    hold_s: tuple[float, float]
    pause_s: tuple[float, float]
    spread_mm: float
    tremor_mm: float


OPERATORS: dict[str, OperatorStyle] = {
    "O1": OperatorStyle("O1", (3.0, 10.0), (15.0, 30.0), (0.2, 0.6), (0.3, 0.8), 30.0, 0.15),
    "O2": OperatorStyle("O2", (2.0, 8.0), (10.0, 20.0), (0.4, 1.0), (0.5, 1.2), 22.0, 0.25),
    "O3": OperatorStyle("O3", (4.0, 11.0), (20.0, 40.0), (0.1, 0.4), (0.2, 0.6), 35.0, 0.10),
    "O4": OperatorStyle("O4", (2.5, 9.0), (12.0, 25.0), (0.3, 0.8), (0.4, 1.0), 28.0, 0.20),
}


def _min_jerk(s: np.ndarray) -> np.ndarray:
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10 - 15 * s + 6 * s * s)


def _segment(t: np.ndarray, t0: float, t1: float, p0: np.ndarray, p1: np.ndarray, out: np.ndarray) -> None:
    m = (t >= t0) & (t < t1)
    s = _min_jerk((t[m] - t0) / max(t1 - t0, 1e-6))
    out[m] = p0 + (p1 - p0) * s[:, None]


def tip_trajectories(task: str, style: OperatorStyle, duration_s: float, rate_hz: float, rng: np.random.Generator) -> dict[str, np.ndarray]:
    """Tip positions (T, 3) of both instruments at ``rate_hz``; z < 0 is indentation depth."""
    if task not in TASKS:
        raise UnknownNameError(f"unknown task '{task}'; valid: {TASKS}")
    t = np.arange(int(round(duration_s * rate_hz))) / rate_hz
    tips = {}
    for side in ("left", "right"):
        tips[side] = np.tile(REST_MM[side], (len(t), 1)).astype(float)
    active = {"right": ["right"], "left": ["left"], "bimanual": ["right", "left"]}[task]
    pos = {side: REST_MM[side].copy() for side in active}
    now, k = float(rng.uniform(0.2, 1.0)), 0
    centre = {side: np.array([15.0 if side == "right" else -15.0, 5.0]) for side in active}
    while now < duration_s:
        side = active[k % len(active)]
        k += 1
        target = centre[side] + rng.normal(0, style.spread_mm / 2, 2)
        r = np.hypot(*target)
        if r > 45.0:
            target *= 45.0 / r
        hover = np.array([target[0], target[1], float(rng.uniform(6, 14))])
        depth = float(rng.uniform(*style.depth_mm))
        press = np.array([target[0], target[1], -depth])
        speed = float(rng.uniform(*style.speed_mm_s))
        t_move = float(np.linalg.norm(hover - pos[side]) / (1.5 * speed) + 0.15)
        t_down = (hover[2] + depth) / speed
        t_hold = float(rng.uniform(*style.hold_s))
        plan = [(t_move, pos[side], hover), (t_down, hover, press), (t_hold, press, press), (t_down * 0.8, press, hover)]
        for dur, p0, p1 in plan:
            _segment(t, now, now + dur, p0, p1, tips[side])
            now += dur
        pos[side] = hover
        # hold the hover until the next press of this instrument
        pause = float(rng.uniform(*style.pause_s))
        m = t >= now
        tips[side][m] = hover
        now += pause
    # hand tremor (8-12 Hz) and slow drift on both instruments
    for side in ("left", "right"):
        f = rng.uniform(8, 12)
        tips[side] += style.tremor_mm * np.stack([np.sin(2 * math.pi * f * t + rng.uniform(0, 6.3)) for _ in range(3)], axis=1)
        # slow postural drift (0.05-0.3 Hz), smooth so that it adds no spurious acceleration
        for axis in range(3):
            for _ in range(2):
                tips[side][:, axis] += rng.uniform(0.1, 0.4) * np.sin(2 * math.pi * rng.uniform(0.05, 0.3) * t + rng.uniform(0, 6.3))
    return tips


def shaft_directions(tip: np.ndarray, side: str) -> np.ndarray:
    """Unit vectors (T, 3) from the trocar to the tip along the instrument shaft."""
    d = tip - TROCARS_MM[side]
    return d / np.linalg.norm(d, axis=1, keepdims=True)


@dataclass(frozen=True)
class Viewing:
    """How one recording is filmed and lit (drawn per recording, so that neither the brightness of a
    dimple nor the colour of the scene is fixed by the depth or the tissue): the light's direction
    (zenith and azimuth angles, rad), the endoscope's distance above the surface (mm; the field of
    view scales with it), the overall illumination gain, the camera's white balance (RGB gains), the
    ambient share of the light, and where the disk's texture lies under the camera (offset mm,
    rotation rad)."""

    light_zenith_rad: float = math.radians(35.0)
    light_azimuth_rad: float = math.radians(40.0)
    camera_distance_mm: float = 100.0
    gain: float = 1.0
    white_balance: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: float = 0.35
    texture_offset_mm: tuple[float, float] = (0.0, 0.0)
    texture_rotation_rad: float = 0.0

    @property
    def light(self) -> np.ndarray:
        """Unit vector (3,) from the surface towards the light."""
        z, a = self.light_zenith_rad, self.light_azimuth_rad
        return np.array([math.sin(z) * math.cos(a), math.sin(z) * math.sin(a), math.cos(z)])

    def view_half_width_mm(self, at_100_mm: float = 70.0) -> float:
        """Half the width of the surface the frame shows (mm): ``at_100_mm`` at 100 mm, in proportion to the distance."""
        return at_100_mm * self.camera_distance_mm / 100.0


def draw_viewing(rng: np.random.Generator) -> Viewing:
    """A recording's camera and lighting: light 15-60 deg from the vertical from any side, camera at
    75-130 mm, illumination gain 0.7-1.3, white balance gains 0.85-1.15 per channel, ambient 0.2-0.5,
    the texture anywhere within 20 mm and at any rotation."""
    return Viewing(light_zenith_rad=math.radians(float(rng.uniform(15.0, 60.0))), light_azimuth_rad=float(rng.uniform(0.0, 2 * math.pi)),
                   camera_distance_mm=float(rng.uniform(75.0, 130.0)), gain=float(rng.uniform(0.7, 1.3)),
                   white_balance=tuple(float(x) for x in rng.uniform(0.85, 1.15, 3)), ambient=float(rng.uniform(0.2, 0.5)),
                   texture_offset_mm=tuple(float(x) for x in rng.uniform(-20.0, 20.0, 2)),
                   texture_rotation_rad=float(rng.uniform(0.0, 2 * math.pi)))
