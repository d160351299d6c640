"""`dinov2`: DINOv2 ViT (`facebook/dinov2-base`) per frame, feature = `pooler_output` (768 for base).

`pooler_output` is the CLS token after the final LayerNorm (design §A4). Preprocessing reproduces the
model's Hugging Face image processor (`preprocessor_config.json` of `facebook/dinov2-base`: bicubic
resize of the shorter side to 256, center crop 224, rescale 1/255, ImageNet mean/std): Pillow's resize
and crop (`resize_center_crop`), then the normalisation in torch. The reference code fed the processor
224 × 224 frames (CenterCrop 128 of the 640 × 480 render, then Resize 224); our frames are rendered square,
so the processor's own 256 → 224 step is the only one left.
"""

from __future__ import annotations

import torch

from ise.encoders.base import TorchVideoEncoder, load_hf_model

__all__ = ["DEFAULT_WEIGHTS", "IMAGENET_MEAN", "IMAGENET_STD", "Dinov2Encoder", "how_to"]

DEFAULT_WEIGHTS = "facebook/dinov2-base"
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)


def how_to() -> str:
    """How to obtain DINOv2 weights for an offline machine."""
    return (
        "To get the DINOv2 weights, on a machine with internet run\n"
        "  python -c \"from transformers import Dinov2Model; "
        f"Dinov2Model.from_pretrained('{DEFAULT_WEIGHTS}').save_pretrained('weights/dinov2-base')\"\n"
        "copy the folder weights/dinov2-base here and set `encode.weights: weights/dinov2-base` in params.yaml "
        f"(or run `hf download {DEFAULT_WEIGHTS}` (formerly `huggingface-cli download`) to fill the Hugging "
        "Face cache and keep the hub id; or pass allow_download=True where the Hub is reachable)."
    )


class Dinov2Encoder(TorchVideoEncoder):
    """DINOv2 CLS features (after LayerNorm) of each frame; compared with cosine similarity."""

    name = "dinov2"
    distance = "cosine"
    resize = 256
    crop = 224
    resample = "bicubic"
    mean = IMAGENET_MEAN
    std = IMAGENET_STD

    def __init__(self, model: torch.nn.Module, *, device: str = "cpu", batch_size: int = 32) -> None:
        super().__init__(model, model.config.hidden_size, device=device, batch_size=batch_size)

    @classmethod
    def from_pretrained(cls, weights: str | None = None, *, device: str = "cpu", batch_size: int = 32,
                        allow_download: bool = False) -> Dinov2Encoder:
        """Load `Dinov2Model` from a `save_pretrained` folder or hub id (default `facebook/dinov2-base`)."""
        from transformers import Dinov2Model

        weights = weights or DEFAULT_WEIGHTS
        model = load_hf_model(Dinov2Model, weights, encoder=cls.name, allow_download=allow_download,
                              how_to=how_to())
        return cls(model, device=device, batch_size=batch_size)

    def forward(self, pixel_values: torch.Tensor) -> torch.Tensor:
        return self.model(pixel_values=pixel_values).pooler_output
