"""Frames of a suture pull from a perspective camera on the semicircular rail.

The camera sits on the rail (radius ``RAIL_RADIUS_MM`` about ``RAIL_CENTRE_MM``, just beside the
stitch) in the x-z plane at the view angle (90 deg: straight above the patch, 30 deg: low over it),
looking at the rail's centre; the pull runs away from the rail side (-x). Per pixel a ray meets the
skin plane; the lift of the skin moves the seen point along the ray (parallax), the in-plane
displacement field moves the texture (the skin point seen came from ``X - u(X)``); shading is
Lambertian under the sequence's light with the normals of the lifted skin; the wound, the stitch
(and the knot at the end of a stitch), the thread (sagging while slack) and the tool are drawn in
3-D and projected. Then vignetting, white balance and sensor noise; supersampled 2x and area-averaged.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from datasets.suture.physics import PullParams, deformation

RAIL_RADIUS_MM = 150.0
RAIL_CENTRE_MM = (-6.0, 0.0, 0.0)  # the rail's centre: between the stitch and the tool, so both are in view
FOV_DEG = 13.0                 # horizontal field of view (about 34 mm of skin across at the rail radius)
PATCH_MM = 80.0                # the textured skin patch, centred on the stitch
SUPERSAMPLE = 2
SKIN_COLOURS = {"Skin1": (0.86, 0.68, 0.60), "Skin2": (0.93, 0.80, 0.72)}  # RGB albedo of the two silicone skins


@dataclass(frozen=True)
class Viewing:
    """One sequence's camera and light: view angle (deg), small placement errors of the camera on
    the rail (mm), light direction, intensity and white balance, sensor noise (grey levels)."""

    view_deg: float
    camera_jitter_mm: tuple[float, float, float]
    light_dir: tuple[float, float, float]
    light_gain: float
    white_balance: tuple[float, float, float]
    noise_levels: float

    @classmethod
    def draw(cls, view_deg: float, rng: np.random.Generator) -> "Viewing":
        el, az = np.radians(rng.uniform(45.0, 80.0)), rng.uniform(0.0, 2 * np.pi)
        return cls(float(view_deg), tuple(rng.normal(0.0, 1.5, 3)), (np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)),
                   float(rng.uniform(0.85, 1.15)), tuple(rng.uniform(0.93, 1.07, 3)), float(rng.uniform(1.5, 3.0)))


class Camera:
    """Pinhole camera at ``view_deg`` on the rail: ``rays`` (H, W, 3) unit directions, ``project``."""

    def __init__(self, view_deg: float, height: int, width: int, jitter_mm=(0.0, 0.0, 0.0)) -> None:
        th = np.radians(view_deg)
        target = np.asarray(RAIL_CENTRE_MM)
        self.center = target + RAIL_RADIUS_MM * np.array([np.cos(th), 0.0, np.sin(th)]) + np.asarray(jitter_mm)
        fwd = (target - self.center) / np.linalg.norm(target - self.center)
        right = np.cross(fwd, [0.0, 1.0, 0.0])
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        self.R = np.stack([right, down, fwd])  # world -> camera rows
        self.h, self.w = height, width
        self.f = (width / 2) / np.tan(np.radians(FOV_DEG / 2))
        j, i = np.meshgrid(np.arange(width) + 0.5 - width / 2, np.arange(height) + 0.5 - height / 2)
        d = self.f * fwd + j[..., None] * right + i[..., None] * down
        self.rays = d / np.linalg.norm(d, axis=-1, keepdims=True)

    def project(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) world points (mm) -> (N, 2) pixel coordinates (x, y)."""
        c = (np.asarray(points) - self.center) @ self.R.T
        return np.stack([self.f * c[:, 0] / c[:, 2] + self.w / 2, self.f * c[:, 1] / c[:, 2] + self.h / 2], axis=1)


def skin_texture(skin: str, px_per_mm: float, rng: np.random.Generator) -> np.ndarray:
    """(S, S, 3) float32 albedo of the patch: the skin's colour with multi-scale mottling and pores
    (a texture offset per application, so colour does not name the sequence)."""
    size = int(PATCH_MM * px_per_mm)
    base = np.asarray(SKIN_COLOURS[skin], dtype=np.float32)
    tex = np.zeros((size, size), np.float32)
    for scale_mm, amp in ((6.0, 0.05), (2.0, 0.05), (0.6, 0.04)):
        noise = rng.normal(0.0, 1.0, (size, size)).astype(np.float32)
        sigma = max(scale_mm * px_per_mm / 2, 0.5)
        noise = cv2.GaussianBlur(noise, (0, 0), sigma)
        tex += amp * noise / (noise.std() + 1e-6)
    pores = rng.random((size, size)) < 0.01
    tex -= 0.12 * cv2.GaussianBlur(pores.astype(np.float32), (0, 0), max(0.15 * px_per_mm, 0.5)) / 0.2
    img = base[None, None, :] * (1.0 + tex[..., None])
    return np.clip(img, 0.0, 1.0).astype(np.float32)


class SutureRenderer:
    """Renders the frames of one sequence (fixed camera, light and texture; moving skin, thread, tool)."""

    def __init__(self, p: PullParams, skin: str, viewing: Viewing, height: int, width: int, texture_seed: int) -> None:
        self.p, self.viewing = p, viewing
        self.H, self.W = height * SUPERSAMPLE, width * SUPERSAMPLE
        self.out_hw = (height, width)
        self.cam = Camera(viewing.view_deg, self.H, self.W, viewing.camera_jitter_mm)
        span_mm = 2 * RAIL_RADIUS_MM * np.tan(np.radians(FOV_DEG / 2))
        self.px_per_mm = max(4.0, 2.0 * self.W / span_mm)
        self.texture = skin_texture(skin, self.px_per_mm, np.random.default_rng(texture_seed))
        rays = self.cam.rays
        t = -self.cam.center[2] / np.minimum(rays[..., 2], -1e-6)
        self.hit = (self.cam.center[:2] + t[..., None] * rays[..., :2]).astype(np.float32)  # (H, W, 2) on the undeformed plane
        self.parallax = (rays[..., :2] / np.minimum(rays[..., 2:3], -1e-6)).astype(np.float32)  # seen point shift per mm of lift
        self.unit_u, self.unit_w, self.unit_grad = (a.astype(np.float32) for a in deformation(p, 1.0, self.hit))
        yy, xx = np.mgrid[0 : self.H, 0 : self.W]
        r2 = ((xx - self.W / 2) ** 2 + (yy - self.H / 2) ** 2) / (self.W / 2) ** 2
        self.vignette = (1.0 - 0.18 * r2).astype(np.float32)[..., None]

    def _skin(self, skin_mm: float) -> np.ndarray:
        p, v = self.p, self.viewing
        # the field is linear in the stitch's displacement: unit fields at the undeformed hit points
        # (first order in the displacement) scaled per frame
        u, w, grad = skin_mm * self.unit_u, skin_mm * self.unit_w, skin_mm * self.unit_grad
        seen = self.hit + w[..., None] * self.parallax           # the lifted skin is met earlier along the ray
        material = seen - u                                     # where the seen skin point was before the pull
        mx = ((material[..., 0] + PATCH_MM / 2) * self.px_per_mm).astype(np.float32)
        my = ((material[..., 1] + PATCH_MM / 2) * self.px_per_mm).astype(np.float32)
        albedo = cv2.remap(self.texture, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        # the wound across the pull: an open cut (condition 1) or closed edges (condition 2)
        gap = 1.2 if p.condition == 1 else 0.25
        wound = np.exp(-0.5 * (material[..., 0] / (gap / 2 + 0.15)) ** 2) * (np.abs(material[..., 1]) < 25)
        albedo = albedo * (1.0 - 0.45 * wound[..., None]) + 0.45 * wound[..., None] * np.array([0.55, 0.18, 0.18], np.float32)
        # stitch hole (and the knot seated on it at the end of a stitch)
        rk = np.hypot(material[..., 0] - p.stitch_mm[0], material[..., 1] - p.stitch_mm[1])
        dot = np.exp(-0.5 * (rk / (0.9 if p.condition == 2 else 0.35)) ** 2) * (0.8 if p.condition == 2 else 0.5)
        albedo = albedo * (1.0 - dot[..., None]) + dot[..., None] * np.array([0.12, 0.10, 0.16], np.float32)
        L = np.asarray(v.light_dir, dtype=np.float32)
        lam = np.clip((L[2] - grad[..., 0] * L[0] - grad[..., 1] * L[1]) / np.sqrt(1.0 + (grad**2).sum(-1)), 0.0, None)[..., None]
        return (albedo * (0.35 + 0.75 * lam)).astype(np.float32)

    def _polyline(self, img: np.ndarray, pts3: np.ndarray, colour, thickness: int) -> None:
        px = np.round(self.cam.project(pts3) * 8).astype(np.int32)  # 3 fractional bits
        cv2.polylines(img, [px.reshape(-1, 1, 2)], False, colour, thickness, cv2.LINE_8, shift=3)

    def frame(self, skin_mm: float, tool_rel_mm: np.ndarray, slack_left_mm: float, rng: np.random.Generator) -> np.ndarray:
        """One (h, w, 3) uint8 frame: skin displacement at the stitch (mm), the tool tip relative to
        the stitch (3,) mm, the thread's remaining slack (mm); ``rng`` draws the sensor noise."""
        p, v = self.p, self.viewing
        img = self._skin(skin_mm)
        pull = p.pull_direction
        stitch = np.array([p.stitch_mm[0], p.stitch_mm[1], 0.0]) + skin_mm * np.r_[pull[:2] / np.linalg.norm(pull[:2]), np.tan(p.elevation_rad)]
        s = np.linspace(0.0, 1.0, 12)[:, None]
        sag = 0.5 * np.sqrt(max(slack_left_mm, 0.0) * p.thread_length_mm)   # a slack thread hangs (inextensible chord)
        thread = stitch + s * (tool_rel_mm - stitch) - (4 * s * (1 - s)) * np.array([0.0, 0.0, sag])
        thread[:, 2] = np.maximum(thread[:, 2], 0.05)
        t_px = max(1, self.W // 60)
        self._polyline(img, thread, (0.10, 0.10, 0.28), t_px)
        # the guide tube and the forceps: a metal shaft from the tip back along the pull and up
        shaft_dir = pull + np.array([0.0, 0.0, 0.6])
        shaft = tool_rel_mm + np.linspace(0, 60, 6)[:, None] * (shaft_dir / np.linalg.norm(shaft_dir))
        self._polyline(img, shaft, (0.62, 0.63, 0.68), max(2, self.W // 18))
        self._polyline(img, shaft[:2], (0.30, 0.30, 0.34), max(1, self.W // 40))
        img = img * self.vignette * v.light_gain * np.asarray(v.white_balance, np.float32)
        img = cv2.resize(img, (self.out_hw[1], self.out_hw[0]), interpolation=cv2.INTER_AREA)
        img = img * 255.0 + rng.normal(0.0, v.noise_levels, img.shape)
        return np.clip(np.round(img), 0, 255).astype(np.uint8)
