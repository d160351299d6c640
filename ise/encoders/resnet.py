"""A ResNet with bottleneck blocks whose parameter names match torchvision's `resnet50`, minus `fc`.

torchvision is not a dependency of this pipeline, but R3M's checkpoint stores a torchvision ResNet-50
(`convnet.fc` replaced by an identity, so no `fc.*` keys). This module rebuilds that network so the
checkpoint loads with strict key matching: `conv1`, `bn1`, `layer{1..4}.{i}.{conv,bn}{1,2,3}`,
`layer{1..4}.0.downsample.{0,1}` — torchvision's ResNet v1.5 (stride on the 3 × 3 convolution).

`width` scales every channel count: the stem has `width` channels, stage k has `width · 2^k` bottleneck
channels and `4 · width · 2^k` outputs, so the pooled feature has 32 · width entries (2048 for the
standard width 64). Small widths and depths (e.g. `layers=(1, 1, 1, 1)`, `width=8`) give tiny networks
for tests.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["Bottleneck", "ResNet"]


class Bottleneck(nn.Module):
    """1×1 reduce → 3×3 (carries the stride) → 1×1 expand (×4), plus the identity or a projection."""

    expansion = 4

    def __init__(self, inplanes: int, planes: int, stride: int = 1) -> None:
        super().__init__()
        out = planes * self.expansion
        self.conv1 = nn.Conv2d(inplanes, planes, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(planes)
        self.conv2 = nn.Conv2d(planes, planes, 3, stride=stride, padding=1, bias=False)
        self.bn2 = nn.BatchNorm2d(planes)
        self.conv3 = nn.Conv2d(planes, out, 1, bias=False)
        self.bn3 = nn.BatchNorm2d(out)
        self.relu = nn.ReLU(inplace=True)
        self.downsample: nn.Module | None = None
        if stride != 1 or inplanes != out:
            self.downsample = nn.Sequential(nn.Conv2d(inplanes, out, 1, stride=stride, bias=False), nn.BatchNorm2d(out))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        identity = x if self.downsample is None else self.downsample(x)
        y = self.relu(self.bn1(self.conv1(x)))
        y = self.relu(self.bn2(self.conv2(y)))
        y = self.bn3(self.conv3(y))
        return self.relu(y + identity)


class ResNet(nn.Module):
    """Bottleneck ResNet without the classifier: `(B, 3, H, W)` normalised images → `(B, 32 · width)`.

    Args:
        layers: blocks per stage; `(3, 4, 6, 3)` is ResNet-50.
        width: stem channels (64 in torchvision); see the module docstring.
    """

    def __init__(self, layers: tuple[int, int, int, int] = (3, 4, 6, 3), width: int = 64) -> None:
        super().__init__()
        layers = tuple(int(n) for n in layers)
        if len(layers) != 4 or min(layers) < 1:
            raise ValueError(f"ResNet: layers must be 4 positive block counts, got {layers}")
        if int(width) < 1:
            raise ValueError(f"ResNet: width must be >= 1, got {width}")
        self.layers, self.width = layers, int(width)
        self.conv1 = nn.Conv2d(3, self.width, 7, stride=2, padding=3, bias=False)
        self.bn1 = nn.BatchNorm2d(self.width)
        self.relu = nn.ReLU(inplace=True)
        self.maxpool = nn.MaxPool2d(3, stride=2, padding=1)
        inplanes = self.width
        for k, n in enumerate(layers):
            planes = self.width * 2**k
            blocks = []
            for i in range(n):
                blocks.append(Bottleneck(inplanes, planes, stride=2 if (i == 0 and k > 0) else 1))
                inplanes = planes * Bottleneck.expansion
            setattr(self, f"layer{k + 1}", nn.Sequential(*blocks))
        self.avgpool = nn.AdaptiveAvgPool2d(1)
        self.out_dim = inplanes
        for m in self.modules():  # torchvision's initialisation
            if isinstance(m, nn.Conv2d):
                nn.init.kaiming_normal_(m.weight, mode="fan_out", nonlinearity="relu")
            elif isinstance(m, nn.BatchNorm2d):
                nn.init.ones_(m.weight)
                nn.init.zeros_(m.bias)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        x = self.maxpool(self.relu(self.bn1(self.conv1(x))))
        x = self.layer4(self.layer3(self.layer2(self.layer1(x))))
        return torch.flatten(self.avgpool(x), 1)
