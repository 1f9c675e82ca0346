"""The endovascular paper's two networks (Zhao et al. 2019, Sec. 2.2-2.3).

``ActionNet``: the action probability estimator, a 2-D CNN of 8 convolutional layers (3 x 3, ReLU)
with 2 x 2 max pooling after conv 1, 2 and 5, then two fully connected layers (FC1 ReLU, FC2 the
action logits; the softmax is applied by the caller / the loss). Input (B, 1, H, W) in [0, 1], the
preprocessed surgical-state image; output (B, n_actions) logits.

``ForceModeNet``: the multi-input 1-D CNN of the operating-force mode recogniser. Conv 1 and conv 2
(1-D, ReLU) run over the last M force values F_t (the window ending at the current sample); their
flattened features are joined by the current value F_ti again at FC1 (Eq. 4: FC1 over (F_t, F_ti)),
FC2 (Eq. 5), then the output layer (logits of normal / abnormal). Input (B, M) standardised force;
output (B, 2) logits.

The paper gives the layer layout, not the widths; the defaults are the CPU sizes of
conf/model/endovascular/cnn.yaml (wider on a GPU through ``channels`` / ``hidden``).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from core.errors import ConfigError

POOL_AFTER = (1, 2, 5)  # 1-based indices of the conv layers followed by max pooling (the paper)


def _he_init(net: nn.Module) -> None:
    """He (Kaiming) normal weights and zero biases for the ReLU layers: eight narrow ReLU convs
    with PyTorch's default init pass too little signal to train quickly."""
    for m in net.modules():
        if isinstance(m, (nn.Conv1d, nn.Conv2d, nn.Linear)):
            nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
            nn.init.zeros_(m.bias)


class ActionNet(nn.Module):
    """8 conv layers of ``channels`` (8 values), pooling after conv 1, 2, 5, FC ``hidden`` -> ``n_actions``."""

    def __init__(self, input_hw: Sequence[int] = (64, 64), channels: Sequence[int] = (8, 8, 16, 16, 16, 32, 32, 32), hidden: int = 64,
                 n_actions: int = 5, dropout: float = 0.0) -> None:
        super().__init__()
        channels = [int(c) for c in channels]
        if len(channels) != 8:
            raise ConfigError(f"the action network has 8 conv layers: channels needs 8 values, got {len(channels)}")
        h, w = (int(v) for v in input_hw)
        if h % 8 or w % 8:
            raise ConfigError(f"input_hw {h}x{w} must be divisible by 8 (three 2x2 max-pooling layers)")
        layers: list[nn.Module] = []
        c_in = 1
        for i, c in enumerate(channels, start=1):
            layers += [nn.Conv2d(c_in, c, 3, padding=1), nn.ReLU(inplace=True)]
            if i in POOL_AFTER:
                layers.append(nn.MaxPool2d(2))
            c_in = c
        self.features = nn.Sequential(*layers)
        self.flat_dim = c_in * (h // 8) * (w // 8)
        self.fc1 = nn.Linear(self.flat_dim, int(hidden))
        self.drop = nn.Dropout(float(dropout))
        self.fc2 = nn.Linear(int(hidden), int(n_actions))
        self.input_hw = (h, w)
        _he_init(self)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        """(B, 1, H, W) -> (B, n_actions) logits."""
        if image.dim() == 3:
            image = image.unsqueeze(1)
        x = self.features(image).flatten(1)
        return self.fc2(self.drop(torch.relu(self.fc1(x))))


class ForceModeNet(nn.Module):
    """Conv1d x 2 over the last ``window`` values, (features, current value) -> FC1 -> FC2 -> logits."""

    def __init__(self, window: int = 50, channels: Sequence[int] = (8, 16), kernel: int = 5, fc: Sequence[int] = (32, 16),
                 n_classes: int = 2) -> None:
        super().__init__()
        channels = [int(c) for c in channels]
        if len(channels) != 2 or len(fc) != 2:
            raise ConfigError(f"the force-mode network has 2 conv and 2 FC layers: got channels {channels}, fc {list(fc)}")
        if int(window) < int(kernel):
            raise ConfigError(f"window {window} is shorter than the kernel {kernel}")
        pad = int(kernel) // 2
        self.conv = nn.Sequential(nn.Conv1d(1, channels[0], int(kernel), padding=pad), nn.ReLU(inplace=True),
                                  nn.Conv1d(channels[0], channels[1], int(kernel), padding=pad), nn.ReLU(inplace=True))
        with torch.no_grad():
            conv_dim = int(self.conv(torch.zeros(1, 1, int(window))).numel())
        self.fc1 = nn.Linear(conv_dim + 1, int(fc[0]))   # Eq. 4: (F_t features, F_ti)
        self.fc2 = nn.Linear(int(fc[0]), int(fc[1]))     # Eq. 5
        self.out = nn.Linear(int(fc[1]), int(n_classes))
        self.window = int(window)
        _he_init(self)

    def forward(self, window: torch.Tensor) -> torch.Tensor:
        """(B, window) standardised force, the last column the current value -> (B, n_classes) logits."""
        if window.shape[-1] != self.window:
            raise ConfigError(f"force window of {window.shape[-1]} values, the network takes {self.window}")
        feats = self.conv(window.unsqueeze(1)).flatten(1)
        x = torch.relu(self.fc1(torch.cat([feats, window[:, -1:]], dim=1)))
        return self.out(torch.relu(self.fc2(x)))
