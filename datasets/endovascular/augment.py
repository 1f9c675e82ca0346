"""The paper's 15x data augmentation of the action network's images (Sec. 2.6: flipping, rotating,
adding Gaussian noise), applied to the training samples of a fold only, after the split.

An augmented pool has ``copies`` samples per original training image (``copies = 15``: the
original plus 14 transformed copies; the paper "augmented by 15 times"). Copy ``k > 0`` of source
image ``i`` is drawn from its own seeded stream (``augment_seed(seed, i, k)``), so a pool is the
same in every process and epoch without being stored: an item is transformed when a batch asks
for it. Each copy: a horizontal flip with probability ``flip_p``, a rotation by U(-max_rotation_deg,
+max_rotation_deg) about the image centre (border filled with the background, 0), then additive
Gaussian noise of SD ``noise_sd`` grey levels, clipped to 0..255. The action label is unchanged (the
paper's choice: the rotate action turns the wire one way, which a flip does not rename).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from core.errors import ConfigError
from datasets.seeding import indexed_seed


@dataclass(frozen=True)
class AugmentSpec:
    """``copies``: samples per original in the training pool (1 = no augmentation)."""

    copies: int = 15
    flip_p: float = 0.5
    max_rotation_deg: float = 15.0
    noise_sd: float = 8.0
    enabled: bool = True

    def __post_init__(self) -> None:
        if int(self.copies) < 1:
            raise ConfigError(f"augment.copies must be >= 1, got {self.copies}")
        if not 0.0 <= float(self.flip_p) <= 1.0:
            raise ConfigError(f"augment.flip_p must be in [0, 1], got {self.flip_p}")
        if float(self.noise_sd) < 0 or float(self.max_rotation_deg) < 0:
            raise ConfigError("augment.noise_sd and augment.max_rotation_deg must be >= 0")

    @property
    def factor(self) -> int:
        """Samples per original image in the training pool."""
        return int(self.copies) if self.enabled else 1


@dataclass(frozen=True)
class CopyParams:
    """The transform of one augmented copy."""

    flip: bool
    angle_deg: float
    noise_seed: int


def augment_seed(seed: int, source: int, copy: int) -> int:
    """Random stream of copy ``copy`` of source image ``source``."""
    return indexed_seed(seed, (7_919, source), (104_723, copy))


def copy_params(spec: AugmentSpec, seed: int, source: int, copy: int) -> CopyParams:
    """The flip, rotation and noise stream of one copy (copy 0 is the original)."""
    rng = np.random.default_rng(augment_seed(seed, source, copy))
    flip = bool(rng.random() < spec.flip_p)
    angle = float(rng.uniform(-spec.max_rotation_deg, spec.max_rotation_deg))
    return CopyParams(flip, angle, int(rng.integers(2**31 - 1)))


def transform(image: np.ndarray, p: CopyParams, noise_sd: float) -> np.ndarray:
    """(H, W) uint8 -> flipped, rotated, noisy (H, W) uint8."""
    out = image[:, ::-1] if p.flip else image
    h, w = out.shape
    if p.angle_deg:
        m = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), p.angle_deg, 1.0)
        out = cv2.warpAffine(np.ascontiguousarray(out), m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    if noise_sd > 0:
        noise = np.random.default_rng(p.noise_seed).normal(0.0, noise_sd, out.shape)
        out = np.clip(out.astype(np.float32) + noise, 0, 255).astype(np.uint8)
    return np.ascontiguousarray(out)


def pool_item(images: np.ndarray, index: int, spec: AugmentSpec, seed: int) -> tuple[np.ndarray, int]:
    """Item ``index`` of the augmented pool over ``images`` (N, H, W): (image, source index)."""
    factor = spec.factor
    source, copy = divmod(int(index), factor)
    if source >= len(images) or index < 0:
        raise IndexError(f"pool item {index} of {len(images) * factor}")
    if copy == 0:
        return images[source], source
    return transform(images[source], copy_params(spec, seed, source, copy), float(spec.noise_sd)), source
