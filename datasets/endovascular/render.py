"""The camera frame of the phantom and the paper's preprocessing, with OpenCV (no OpenGL).

``raw_frame``: a DSA-like grey image (the phantom's contrast-filled lumen dark on a bright field, the
guidewire darker still, vignetting, blur and sensor noise) at ``raw_scale`` x the network's size.
``observe``: the action network's input (Sec. 2.2): Canny contours of the wire and the vessel walls
from the raw frame, the target area marked (a circle) and the centre line from the start to the target
drawn (grey), downsampled to (H, W) uint8 with max-pooling so thin contours survive.

Settings (``dataset.render``): size [H, W], raw_scale, canny [low, high], blur_px, noise_sd (grey
levels), target_radius_mm, margin_mm, view, tip_view_mm.

``view``: ``full`` shows the whole phantom (the paper's input); ``tip`` (a deviation from the paper, made
for a 64 px network input on CPU) is a tip-following region of interest, the view a C-arm operator
collimates on the tip: a square of ``tip_view_mm`` side centred at the wire's tip (image axes fixed to
the phantom, no rotation), so the J tip's orientation spans many pixels. The centre line start ->
target is drawn where it crosses the crop; the target is its circle when inside the crop, else a
marker (a filled disc) on the crop's border in the direction of the target. Nothing of the action or
its label is drawn.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, fields
from functools import lru_cache
from typing import Any

import cv2
import numpy as np

from core.errors import ConfigError, UnknownNameError
from datasets.endovascular.phantom import Phantom

CENTRELINE_GREY = 128
CONTOUR_GREY = 255


@dataclass(frozen=True)
class RenderConfig:
    """Image settings (``dataset.render``)."""

    size: tuple[int, int] = (64, 64)
    raw_scale: int = 4
    canny: tuple[int, int] = (40, 110)
    blur_px: float = 1.2
    noise_sd: float = 6.0
    target_radius_mm: float = 4.0
    margin_mm: float = 4.0
    wire_width_mm: float = 0.9
    view: str = "full"
    tip_view_mm: float = 24.0

    @classmethod
    def from_config(cls, cfg: Mapping[str, Any] | "RenderConfig" | None) -> "RenderConfig":
        if cfg is None:
            return cls()
        if isinstance(cfg, RenderConfig):
            return cfg
        known = {f.name for f in fields(cls)}
        extra = set(cfg) - known
        if extra:
            raise UnknownNameError(f"dataset.render: unknown keys {sorted(extra)}; valid: {sorted(known)}")
        d = dict(cfg)
        for k in ("size", "canny"):
            if k in d:
                d[k] = tuple(int(v) for v in d[k])
        for k in ("raw_scale",):
            if k in d:
                d[k] = int(d[k])
        for k in ("blur_px", "noise_sd", "target_radius_mm", "margin_mm", "wire_width_mm", "tip_view_mm"):
            if k in d:
                d[k] = float(d[k])
        if "view" in d:
            d["view"] = str(d["view"])
        return cls(**d)

    def __post_init__(self) -> None:
        if self.view not in VIEWS:
            raise ConfigError(f"dataset.render.view: {self.view!r} is not one of {list(VIEWS)}")
        if self.view == "tip" and not self.tip_view_mm > 0:
            raise ConfigError(f"dataset.render.tip_view_mm must be > 0 mm, got {self.tip_view_mm}")


VIEWS = ("full", "tip")


class View:
    """The mapping mm -> pixel of a phantom's square field of view in an image of (h, w) pixels."""

    def __init__(self, ph: Phantom, h: int, w: int, margin_mm: float) -> None:
        x0, y0, x1, y1 = ph.extent_mm
        cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        half = 0.5 * max(x1 - x0, y1 - y0) + margin_mm
        self.h, self.w = h, w
        self.scale = min(h, w) / (2 * half)          # px / mm
        self.origin = np.array([cx - half, cy + half])

    @classmethod
    def window(cls, origin_mm: np.ndarray, scale: float, h: int, w: int) -> "View":
        """A view of (h, w) px at ``scale`` px / mm whose top-left corner is ``origin_mm`` (x, y)."""
        v = cls.__new__(cls)
        v.h, v.w, v.scale, v.origin = int(h), int(w), float(scale), np.asarray(origin_mm, float).copy()
        return v

    def contains(self, xy: np.ndarray) -> bool:
        """Whether the point (2,) mm lies inside the image."""
        p = (np.asarray(xy, float) - self.origin) * np.array([1.0, -1.0]) * self.scale
        return bool(0 <= p[0] < self.w and 0 <= p[1] < self.h)

    def px(self, xy: np.ndarray) -> np.ndarray:
        """Points (n, 2) mm -> pixel coordinates (n, 2) int32 (x right, y down)."""
        xy = np.atleast_2d(np.asarray(xy, float))
        return np.round(np.stack([(xy[:, 0] - self.origin[0]) * self.scale, (self.origin[1] - xy[:, 1]) * self.scale], 1)).astype(np.int32)


def _state(source: Any) -> tuple[Phantom, np.ndarray, np.ndarray]:
    if isinstance(source, tuple):
        ph, wire, target = source
        return ph, np.asarray(wire, float), np.asarray(target, float)
    return source.phantom, source.wire_xy(), source.phantom.target


def _lumen_mask(ph: Phantom, view: View) -> np.ndarray:
    mask = np.zeros((view.h, view.w), np.uint8)
    for v in ph.vessels:
        p = view.px(v.points)
        for k in range(len(p)):
            cv2.circle(mask, tuple(int(c) for c in p[k]), max(1, int(round(v.radius[k] * view.scale))), 255, -1, cv2.LINE_AA)
    for pl in ph.plaques:
        cv2.fillPoly(mask, [view.px(pl.corners())], 0, cv2.LINE_AA)
    return mask


_STATIC: dict[tuple, np.ndarray] = {}
_CANVAS: dict[tuple, tuple[View, np.ndarray]] = {}


def _phantom_key(ph: Phantom) -> tuple:
    return (ph.id, ph.kind, ph.index, len(ph.vessels), len(ph.plaques), float(ph.vessels[0].points[-1, 0]))


@lru_cache(maxsize=8)
def _vignette(h: int, w: int) -> np.ndarray:
    """The bright field with vignetting (h, w) float32 grey levels (cached: read only)."""
    yy, xx = np.mgrid[0:h, 0:w]
    r2 = ((xx - w / 2) / (w / 2)) ** 2 + ((yy - h / 2) / (h / 2)) ** 2
    return (210.0 - 35.0 * r2).astype(np.float32)


def _static_frame(ph: Phantom, view: View, margin_mm: float) -> np.ndarray:
    """The frame without the wire (h, w) float32: bright field with vignetting, the contrast-filled
    lumen darker; cached per phantom and view (it does not change while the wire moves)."""
    key = (*_phantom_key(ph), view.h, view.w, margin_mm)
    if key not in _STATIC:
        if len(_STATIC) > 64:
            _STATIC.clear()
        img = _vignette(view.h, view.w)
        _STATIC[key] = np.where(_lumen_mask(ph, view) > 127, img - 110.0, img).astype(np.float32)
    return _STATIC[key]


def _lumen_canvas(ph: Phantom, scale: float, pad_mm: float) -> tuple[View, np.ndarray]:
    """The whole phantom's lumen mask (bool) at ``scale`` px / mm with ``pad_mm`` around it, cached per
    phantom and scale: the tip view's crops are cut from it (drawing the lumen per frame is slow)."""
    key = (*_phantom_key(ph), round(scale, 9), round(pad_mm, 6))
    if key not in _CANVAS:
        if len(_CANVAS) > 16:
            _CANVAS.clear()
        x0, y0, x1, y1 = ph.extent_mm
        w = int(np.ceil((x1 - x0 + 2 * pad_mm) * scale)) + 1
        h = int(np.ceil((y1 - y0 + 2 * pad_mm) * scale)) + 1
        view = View.window(np.array([x0 - pad_mm, y1 + pad_mm]), scale, h, w)
        _CANVAS[key] = (view, _lumen_mask(ph, view) > 127)
    return _CANVAS[key]


def frame_view(ph: Phantom, tip_xy: np.ndarray, h: int, w: int, c: RenderConfig) -> View:
    """The view of an (h, w) px frame: the whole phantom (``full``) or the ``tip_view_mm`` square centred
    at the tip (``tip``; its corner snapped to the lumen canvas' pixel grid, so the tip is within one raw
    pixel of the centre)."""
    if c.view == "full":
        return View(ph, h, w, c.margin_mm)
    scale = min(h, w) / c.tip_view_mm
    canvas, _ = _lumen_canvas(ph, scale, c.tip_view_mm)
    tip = np.asarray(tip_xy, float).reshape(2)
    corner = tip + np.array([-0.5 * w, 0.5 * h]) / scale
    offset = np.round((corner - canvas.origin) * np.array([1.0, -1.0]) * scale)
    return View.window(canvas.origin + offset * np.array([1.0, -1.0]) / scale, scale, h, w)


def _tip_static(ph: Phantom, view: View, c: RenderConfig) -> np.ndarray:
    """The tip view's frame without the wire (h, w) float32: the crop of the cached lumen canvas."""
    canvas, lumen = _lumen_canvas(ph, view.scale, c.tip_view_mm)
    ox, oy = (int(v) for v in np.round((view.origin - canvas.origin) * np.array([1.0, -1.0]) * view.scale))
    crop = np.zeros((view.h, view.w), bool)
    ys, xs = slice(max(oy, 0), min(oy + view.h, lumen.shape[0])), slice(max(ox, 0), min(ox + view.w, lumen.shape[1]))
    if ys.stop > ys.start and xs.stop > xs.start:
        crop[ys.start - oy: ys.stop - oy, xs.start - ox: xs.stop - ox] = lumen[ys, xs]
    img = _vignette(view.h, view.w)
    return np.where(crop, img - 110.0, img)


def raw_frame(source: Any, cfg: Mapping[str, Any] | RenderConfig | None = None, rng: np.random.Generator | None = None) -> np.ndarray:
    """The grey camera frame (raw_scale*H, raw_scale*W) uint8 of a sim or (phantom, wire_xy, target)."""
    c = RenderConfig.from_config(cfg)
    ph, wire, _ = _state(source)
    h, w = c.size[0] * c.raw_scale, c.size[1] * c.raw_scale
    view = frame_view(ph, wire[-1], h, w, c)
    rng = rng if rng is not None else np.random.default_rng(0)
    img = _static_frame(ph, view, c.margin_mm).copy() if c.view == "full" else _tip_static(ph, view, c)
    inside = wire[:, 0] > -2.0
    pts = view.px(wire[inside] if inside.sum() > 1 else wire)
    cv2.polylines(img, [pts], False, 25.0, max(1, int(round(c.wire_width_mm * view.scale))), cv2.LINE_8)   # the wire, darkest
    if c.blur_px > 0:
        img = cv2.GaussianBlur(img, (0, 0), c.blur_px * c.raw_scale / 2)
    if c.noise_sd > 0:                      # sensor noise, seeded from ``rng`` (OpenCV's generator is fast)
        cv2.setRNGSeed(int(rng.integers(2**31)))
        noise = np.empty_like(img)
        cv2.randn(noise, 0.0, float(c.noise_sd))
        img += noise
    return np.clip(img, 0, 255).astype(np.uint8)


def preprocess(raw: np.ndarray, ph: Phantom, target: np.ndarray, cfg: Mapping[str, Any] | RenderConfig | None = None,
               tip_xy: np.ndarray | None = None) -> np.ndarray:
    """The paper's preprocessing of a raw frame: Canny contours, target circle (in the tip view: a
    border marker towards the target when it is outside the crop), start->target centre line;
    max-pooled to ``size`` (H, W) uint8. ``tip_xy`` (2,) mm: the tip the ``tip`` view is centred at."""
    c = RenderConfig.from_config(cfg)
    h, w = raw.shape
    if c.view == "tip" and tip_xy is None:
        raise ConfigError("render.preprocess: the tip view needs tip_xy")
    view = frame_view(ph, tip_xy if tip_xy is not None else np.zeros(2), h, w, c)
    out = contours_with_centreline(raw, c.canny, view.px(ph.route_centreline), c.raw_scale)
    target = np.asarray(target, float).reshape(2)
    if c.view == "full" or view.contains(target) or np.hypot(*(target - np.asarray(tip_xy, float))) <= c.target_radius_mm + 0.5 * c.tip_view_mm:
        draw_target(out, view.px(target)[0], c.target_radius_mm * view.scale, c.raw_scale)
    else:
        cv2.circle(out, tuple(int(v) for v in border_marker(view, target)), 3 * c.raw_scale // 2, CONTOUR_GREY, -1)
    return max_pool(out, c.raw_scale, c.size)


def contours_with_centreline(raw: np.ndarray, canny: tuple[int, int], centreline_px: np.ndarray, raw_scale: int) -> np.ndarray:
    """Canny contours (CONTOUR_GREY) of a raw grey frame (h, w) uint8 after a 5 x 5 Gaussian blur, over the
    centre line polyline (n, 2) int px drawn at CENTRELINE_GREY, ``raw_scale // 2`` px wide (the paper's
    preprocessing at the raw resolution; the simulator's and the importer's)."""
    edges = cv2.Canny(cv2.GaussianBlur(raw, (5, 5), 0), int(canny[0]), int(canny[1]))
    out = np.zeros_like(edges)
    if len(centreline_px) > 1:
        cv2.polylines(out, [np.asarray(centreline_px, np.int32)], False, CENTRELINE_GREY, max(1, raw_scale // 2))
    return np.maximum(out, edges)


def draw_target(out: np.ndarray, centre_px: np.ndarray, radius_px: float, raw_scale: int) -> None:
    """The target area's circle (CONTOUR_GREY) on ``out`` in place."""
    cv2.circle(out, tuple(int(v) for v in centre_px), int(round(radius_px)), CONTOUR_GREY, max(1, raw_scale // 2))


def max_pool(out: np.ndarray, s: int, size: tuple[int, int]) -> np.ndarray:
    """s x s max-pool of a raw-resolution frame to ``size`` (H, W) uint8 (thin contours survive)."""
    H, W = size
    return np.ascontiguousarray(cv2.dilate(out[: H * s, : W * s], np.ones((s, s), np.uint8), anchor=(0, 0))[::s, ::s])


def border_marker(view: View, target: np.ndarray) -> np.ndarray:
    """The pixel (2,) where the ray from the view's centre towards ``target`` (mm) leaves the image,
    pulled in by 3 % of its size (the tip view's target marker when the target is outside the crop)."""
    centre = np.array([view.w / 2.0, view.h / 2.0])
    d = view.px(target)[0].astype(float) - centre
    d /= max(float(np.abs(d / centre).max()), 1e-9)
    return np.round(centre + 0.94 * d).astype(np.int32)


def observe(source: Any, cfg: Mapping[str, Any] | RenderConfig | None = None, rng: np.random.Generator | None = None) -> np.ndarray:
    """The action network's input (H, W) uint8 for a sim or (phantom, wire_xy, target)."""
    ph, wire, target = _state(source)
    return preprocess(raw_frame(source, cfg, rng), ph, target, cfg, tip_xy=wire[-1])
