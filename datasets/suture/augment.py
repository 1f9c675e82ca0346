"""The paper's image augmentations (Sec. 3.3), applied to training frames only, and the
preprocessing of every frame: uint8 RGB -> [0, 1] -> (augmented) -> resized -> [-1, 1].

Random crop: a box of 0.5-1.0 of the frame's area with width / height 0.5-1.5 (torchvision's
RandomResizedCrop: the ratio drawn log-uniformly; a centre crop when no box fits), resized back;
brightness: + U(-0.125, 0.125), clamped to [0, 1]; saturation and contrast: x U(0.5, 1.5); hue:
+ U(-0.2, 0.2) of the colour circle. The paper's values follow TensorFlow's ``random_*`` ops; the
operations are torchvision's, which differ in detail: saturation blends with the grey image (TF
scales S in HSV) and contrast scales about the grey mean (TF: each channel's mean)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torchvision.transforms import v2
from torchvision.transforms.v2 import functional as TF


@dataclass(frozen=True)
class AugmentSpec:
    crop_area: tuple[float, float] = (0.5, 1.0)
    crop_ratio: tuple[float, float] = (0.5, 1.5)
    brightness: float = 0.125
    saturation: tuple[float, float] = (0.5, 1.5)
    contrast: tuple[float, float] = (0.5, 1.5)
    hue: float = 0.2
    enabled: bool = True


def _u(lo: float, hi: float) -> float:
    return float(torch.empty(1).uniform_(lo, hi))


def augment(img: torch.Tensor, spec: AugmentSpec) -> torch.Tensor:
    """One (3, H, W) float image in [0, 1] -> augmented, same size, in [0, 1] (torch's RNG)."""
    h, w = img.shape[-2:]
    i, j, ch, cw = v2.RandomResizedCrop.get_params(img, scale=list(spec.crop_area), ratio=list(spec.crop_ratio))
    img = TF.resized_crop(img, i, j, ch, cw, [h, w], antialias=True)
    img = (img + _u(-spec.brightness, spec.brightness)).clamp(0, 1)
    img = TF.adjust_saturation(img, _u(*spec.saturation))
    img = TF.adjust_hue(img, _u(-spec.hue, spec.hue))
    img = TF.adjust_contrast(img, _u(*spec.contrast))
    return img.clamp(0, 1)


def preprocess(frames: torch.Tensor, input_hw: tuple[int, int], spec: AugmentSpec | None = None) -> torch.Tensor:
    """(B, H, W, 3) uint8 -> (B, 3, h, w) float in [-1, 1]; augmented when ``spec`` is given and enabled."""
    # contiguous NCHW first, then in place: the same arithmetic as (x / 255 - 0.5) * 2 on the permuted view,
    # bit for bit, at a third of the cost (elementwise ops on the permuted strides dominated a cached batch)
    x = frames.permute(0, 3, 1, 2).contiguous().float().div_(255.0)
    if spec is not None and spec.enabled:
        x = torch.stack([augment(im, spec) for im in x])
    if tuple(x.shape[-2:]) != tuple(input_hw):
        x = torch.nn.functional.interpolate(x, size=tuple(input_hw), mode="bilinear", align_corners=False, antialias=True)
    return x.sub_(0.5).mul_(2.0)
