"""The light Inception-ResNet-v2 encoder of the suture paper (Fig. 4): stem, 3 x Inception-ResNet-A,
Reduction-A, 5 x Inception-ResNet-B, Reduction-B, 3 x Inception-ResNet-C, a 1 x 1 convolution to
1536 channels and global average pooling (the 1536-d feature of stage 2), then one FC to the force.

Filters follow Szegedy et al. (2017) / timm's ``inception_resnet_v2``; the stem and the two
reductions run at ``stem_scale`` (the paper: half) of their filters, so the residual widths of the
A / B / C blocks are 160 / 544 / 1040 instead of 320 / 1088 / 2080. ``width`` scales every filter
(the CPU option: 0.25 at the default size); ``padding='same'`` pads every convolution so small
frames (48 x 64) survive the five stride-2 steps, ``'valid'`` is the original (needs >= 75 px).
"""

from __future__ import annotations

import torch
from torch import nn

from core.errors import ConfigError

PAPER_PARAMETERS = 22_294_560  # the paper's count of its modified network (Sec. 3.4.1)


def _c(n: float) -> int:
    return max(1, int(round(n)))


class ConvBN(nn.Module):
    """Convolution (no bias) -> BatchNorm (eps 1e-3) -> ReLU."""

    def __init__(self, cin: int, cout: int, k, stride: int = 1, padding="valid") -> None:
        super().__init__()
        k = (k, k) if isinstance(k, int) else tuple(k)
        if padding == "same":
            pad = (k[0] // 2, k[1] // 2)
        elif padding == "valid":
            pad = (0, 0)
        else:  # explicit: the original's padded convolutions inside blocks
            pad = padding
        self.conv = nn.Conv2d(cin, cout, k, stride, pad, bias=False)
        self.bn = nn.BatchNorm2d(cout, eps=1e-3)
        self.act = nn.ReLU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(self.bn(self.conv(x)))


def _same(k) -> tuple[int, int]:
    k = (k, k) if isinstance(k, int) else k
    return (k[0] // 2, k[1] // 2)


class Stem(nn.Module):
    """299 -> 35 (valid) or / 8 (same); output ``(96 + 64 + 96 + 64) * s`` channels (Mixed-5b)."""

    def __init__(self, s: float, padding: str) -> None:
        super().__init__()
        p = padding
        self.pool_pad = 0 if p == "valid" else 1
        self.c1a, self.c2a = ConvBN(3, _c(32 * s), 3, 2, p), ConvBN(_c(32 * s), _c(32 * s), 3, 1, p)
        self.c2b = ConvBN(_c(32 * s), _c(64 * s), 3, 1, _same(3))
        self.c3b, self.c4a = ConvBN(_c(64 * s), _c(80 * s), 1), ConvBN(_c(80 * s), _c(192 * s), 3, 1, p)
        cin = _c(192 * s)
        self.b0 = ConvBN(cin, _c(96 * s), 1)
        self.b1 = nn.Sequential(ConvBN(cin, _c(48 * s), 1), ConvBN(_c(48 * s), _c(64 * s), 5, 1, _same(5)))
        self.b2 = nn.Sequential(ConvBN(cin, _c(64 * s), 1), ConvBN(_c(64 * s), _c(96 * s), 3, 1, _same(3)),
                                ConvBN(_c(96 * s), _c(96 * s), 3, 1, _same(3)))
        self.b3 = nn.Sequential(nn.AvgPool2d(3, 1, 1, count_include_pad=False), ConvBN(cin, _c(64 * s), 1))
        self.out_channels = _c(96 * s) + _c(64 * s) + _c(96 * s) + _c(64 * s)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.c2b(self.c2a(self.c1a(x)))
        x = nn.functional.max_pool2d(x, 3, 2, self.pool_pad)
        x = self.c4a(self.c3b(x))
        x = nn.functional.max_pool2d(x, 3, 2, self.pool_pad)
        return torch.cat([self.b0(x), self.b1(x), self.b2(x), self.b3(x)], 1)


class ResidualBlock(nn.Module):
    """Inception-ResNet block: branches -> concat -> 1 x 1 conv (with bias) back to ``c`` channels,
    scaled and added to the input; ReLU unless ``activate`` is False (the last C block)."""

    def __init__(self, c: int, branches: list[nn.Module], cat: int, scale: float, activate: bool = True) -> None:
        super().__init__()
        self.branches = nn.ModuleList(branches)
        self.up = nn.Conv2d(cat, c, 1, bias=True)
        self.scale, self.activate = scale, activate

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        out = x + self.scale * self.up(torch.cat([b(x) for b in self.branches], 1))
        return torch.relu(out) if self.activate else out


def block_a(c: int, w: float) -> ResidualBlock:
    b = [ConvBN(c, _c(32 * w), 1),
         nn.Sequential(ConvBN(c, _c(32 * w), 1), ConvBN(_c(32 * w), _c(32 * w), 3, 1, _same(3))),
         nn.Sequential(ConvBN(c, _c(32 * w), 1), ConvBN(_c(32 * w), _c(48 * w), 3, 1, _same(3)), ConvBN(_c(48 * w), _c(64 * w), 3, 1, _same(3)))]
    return ResidualBlock(c, b, _c(32 * w) * 2 + _c(64 * w), 0.17)


def block_b(c: int, w: float) -> ResidualBlock:
    b = [ConvBN(c, _c(192 * w), 1),
         nn.Sequential(ConvBN(c, _c(128 * w), 1), ConvBN(_c(128 * w), _c(160 * w), (1, 7), 1, _same((1, 7))),
                       ConvBN(_c(160 * w), _c(192 * w), (7, 1), 1, _same((7, 1))))]
    return ResidualBlock(c, b, _c(192 * w) * 2, 0.10)


def block_c(c: int, w: float, activate: bool = True) -> ResidualBlock:
    b = [ConvBN(c, _c(192 * w), 1),
         nn.Sequential(ConvBN(c, _c(192 * w), 1), ConvBN(_c(192 * w), _c(224 * w), (1, 3), 1, _same((1, 3))),
                       ConvBN(_c(224 * w), _c(256 * w), (3, 1), 1, _same((3, 1))))]
    return ResidualBlock(c, b, _c(192 * w) + _c(256 * w), 0.20, activate)


class Reduction(nn.Module):
    """Concatenated stride-2 branches and a max-pool branch (the input passes through)."""

    def __init__(self, branches: list[nn.Module], pool_pad: int) -> None:
        super().__init__()
        self.branches = nn.ModuleList(branches)
        self.pool_pad = pool_pad

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.cat([b(x) for b in self.branches] + [nn.functional.max_pool2d(x, 3, 2, self.pool_pad)], 1)


class LightInceptionResNetV2(nn.Module):
    """(B, 3, H, W) in [-1, 1] -> ``features``: (B, feature_dim) pooled, ``forward``: (B,) force (N).

    ``blocks``: (A, B, C) counts (the paper: 3, 5, 3); ``stem_scale``: filters of the stem and the
    reductions (the paper: 0.5); ``width``: every filter (1.0 = the paper); ``padding``: valid | same."""

    def __init__(self, width: float = 1.0, stem_scale: float = 0.5, blocks: tuple[int, int, int] = (3, 5, 3), padding: str = "valid",
                 dropout: float = 0.0) -> None:
        super().__init__()
        if padding not in ("valid", "same"):
            raise ConfigError(f"padding must be 'valid' or 'same', got {padding!r}")
        w, s = float(width), float(stem_scale) * float(width)
        pp = 0 if padding == "valid" else 1
        self.stem = Stem(s, padding)
        ca = self.stem.out_channels
        self.blocks_a = nn.Sequential(*[block_a(ca, w) for _ in range(blocks[0])])
        ra = [ConvBN(ca, _c(384 * s), 3, 2, padding),
              nn.Sequential(ConvBN(ca, _c(256 * s), 1), ConvBN(_c(256 * s), _c(256 * s), 3, 1, _same(3)), ConvBN(_c(256 * s), _c(384 * s), 3, 2, padding))]
        self.reduction_a = Reduction(ra, pp)
        cb = ca + 2 * _c(384 * s)
        self.blocks_b = nn.Sequential(*[block_b(cb, w) for _ in range(blocks[1])])
        rb = [nn.Sequential(ConvBN(cb, _c(256 * s), 1), ConvBN(_c(256 * s), _c(384 * s), 3, 2, padding)),
              nn.Sequential(ConvBN(cb, _c(256 * s), 1), ConvBN(_c(256 * s), _c(288 * s), 3, 2, padding)),
              nn.Sequential(ConvBN(cb, _c(256 * s), 1), ConvBN(_c(256 * s), _c(288 * s), 3, 1, _same(3)), ConvBN(_c(288 * s), _c(320 * s), 3, 2, padding))]
        self.reduction_b = Reduction(rb, pp)
        cc = cb + _c(384 * s) + _c(288 * s) + _c(320 * s)
        self.blocks_c = nn.Sequential(*[block_c(cc, w, activate=i < blocks[2] - 1) for i in range(blocks[2])])
        self.feature_dim = _c(1536 * w)
        self.head_conv = ConvBN(cc, self.feature_dim, 1)
        self.dropout = nn.Dropout(dropout)
        self.fc = nn.Linear(self.feature_dim, 1)
        self.widths = {"A": ca, "B": cb, "C": cc}

    def features(self, x: torch.Tensor) -> torch.Tensor:
        x = self.blocks_c(self.reduction_b(self.blocks_b(self.reduction_a(self.blocks_a(self.stem(x))))))
        return self.head_conv(x).mean((2, 3))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.fc(self.dropout(self.features(x))).squeeze(-1)


def parameter_count(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
