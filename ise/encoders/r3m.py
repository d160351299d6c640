"""`r3m`: R3M's ResNet-50 (Nair et al. 2022) per frame, loaded from its released checkpoint; 2048 features.

R3M's forward (`r3m/models/models_r3m.py` `R3M.forward`) takes images in [0, 255], divides by 255,
normalises with the ImageNet mean/std and runs the torchvision ResNet-50 whose `fc` is an identity;
`R3MNet` does exactly that. Frames reach it as the reference's R3M path resized them (CenterCrop then
`Resize(224)` of the PIL image: bilinear, antialiased), as uint8 values in [0, 255]. The reference code
fed `ToTensor()` output in [0, 1] instead, so R3M saw almost black images (design §A4 caveats, §12
item 12); that scale bug is not reproduced here.

Checkpoint format (`r3m_50/model.pt`): `{"r3m": state_dict, ...}`, the state dict of the
`DataParallel`-wrapped R3M module: `module.convnet.<torchvision resnet50 key>` plus language-head keys
(`module.lang_enc.*`, `module.lang_rew.*`), which are ignored. The ResNet loads with strict key matching.
An optional `"config": {"layers": [3, 4, 6, 3], "width": 64}` entry describes another ResNet (used by the
tests for a tiny network); without it the network is ResNet-50.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

from ise.encoders.base import TorchVideoEncoder, WeightsNotFoundError
from ise.encoders.dinov2 import IMAGENET_MEAN, IMAGENET_STD
from ise.encoders.resnet import ResNet

__all__ = ["CONVNET_PREFIXES", "R3MEncoder", "R3MNet", "how_to", "load_r3m_checkpoint"]

CONVNET_PREFIXES = ("module.convnet.", "convnet.")
"""State-dict prefixes of the visual encoder (with and without the DataParallel `module.`)."""
R3M50_URL = "https://drive.google.com/uc?id=1Xu0ssuG0N1zjZS54wmWzJ7-nb0-7XzbA"
"""`r3m_50/model.pt` as downloaded by R3M's own `load_r3m("resnet50")` (facebookresearch/r3m)."""


def how_to() -> str:
    """How to obtain the R3M ResNet-50 checkpoint for an offline machine."""
    return (
        "To get the R3M weights, on a machine with internet download R3M's ResNet-50 checkpoint "
        "(`r3m_50/model.pt`, the file facebookresearch/r3m's `load_r3m(\"resnet50\")` fetches), e.g.\n"
        f"  pip install gdown && gdown -O weights/r3m_50/model.pt '{R3M50_URL}'\n"
        "copy it here and set `encode.weights: weights/r3m_50/model.pt` in params.yaml."
    )


class R3MNet(nn.Module):
    """R3M's visual encoder: `(B, 3, 224, 224)` in [0, 255] → `/255` → ImageNet normalisation → ResNet."""

    def __init__(self, convnet: ResNet) -> None:
        super().__init__()
        self.convnet = convnet
        self.register_buffer("mean", torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(IMAGENET_STD).view(1, 3, 1, 1), persistent=False)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        return self.convnet((obs.float() / 255.0 - self.mean) / self.std)


def load_r3m_checkpoint(path: str | Path | None) -> ResNet:
    """Build the ResNet of an R3M checkpoint and load its `convnet` weights (strict key matching).

    Raises:
        WeightsNotFoundError: `path` is None or no such file (the message says how to get it).
        ValueError: unreadable file, no `"r3m"` entry, no convnet keys, a bad `"config"`, or keys that
            do not match the ResNet (missing / unexpected / wrong shape).
    """
    if path is None:
        raise WeightsNotFoundError("r3m: no weights given (weights=None); R3M has no default location, "
                                   f"point `weights` at R3M's `r3m_50/model.pt`.\n{how_to()}")
    path = Path(path).expanduser()
    if not path.is_file():
        raise WeightsNotFoundError(f"r3m: checkpoint file {str(path)!r} not found.\n{how_to()}")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001 - unpickling raises many types
        raise ValueError(f"r3m: cannot read checkpoint {str(path)!r}: {e.__class__.__name__}: {e}") from e
    if not isinstance(ckpt, dict) or "r3m" not in ckpt:
        keys = list(ckpt)[:10] if isinstance(ckpt, dict) else type(ckpt).__name__
        raise ValueError(f"r3m: {str(path)!r} is not an R3M checkpoint: expected a dict with key 'r3m', got {keys}")
    state = ckpt["r3m"]
    convnet: dict[str, Any] = {}
    for prefix in CONVNET_PREFIXES:
        convnet = {k[len(prefix):]: v for k, v in state.items() if k.startswith(prefix)}
        if convnet:
            break
    if not convnet:
        raise ValueError(f"r3m: {str(path)!r} has no convnet weights (keys starting with {' or '.join(CONVNET_PREFIXES)}); "
                         f"first keys: {list(state)[:5]}")
    config = dict(ckpt.get("config") or {})
    unknown = set(config) - {"layers", "width"}
    if unknown:
        raise ValueError(f"r3m: unknown checkpoint config keys {sorted(unknown)}; allowed: layers, width")
    net = ResNet(layers=tuple(config.get("layers", (3, 4, 6, 3))), width=int(config.get("width", 64)))
    try:
        net.load_state_dict(convnet, strict=True)
    except RuntimeError as e:
        raise ValueError(f"r3m: {str(path)!r} does not match ResNet(layers={net.layers}, width={net.width}): {e}") from e
    return net


class R3MEncoder(TorchVideoEncoder):
    """R3M features (2048 for ResNet-50) of each frame; compared with L2 distance (design §A6)."""

    name = "r3m"
    distance = "l2"
    resize = 224
    crop = 224
    resample = "bilinear"
    mean = None  # R3MNet normalises [0, 255] input itself

    def __init__(self, model: R3MNet, *, device: str = "cpu", batch_size: int = 32) -> None:
        super().__init__(model, model.convnet.out_dim, device=device, batch_size=batch_size)

    @classmethod
    def from_checkpoint(cls, weights: str | Path | None, *, device: str = "cpu", batch_size: int = 32) -> R3MEncoder:
        """Load R3M from its checkpoint file (see the module docstring for the format)."""
        return cls(R3MNet(load_r3m_checkpoint(weights)), device=device, batch_size=batch_size)

    def forward(self, pixel_values: torch.Tensor) -> torch.Tensor:
        return self.model(pixel_values)
