"""`clip`: the image tower of CLIP ViT-B/32 (`openai/clip-vit-base-patch32`), feature = `image_embeds` (512).

`CLIPVisionModelWithProjection(...).image_embeds` is the projected, *unnormalised* pooled CLS token,
the same vector as `CLIPModel.get_image_features` (design §A4; in transformers 5 that method returns a
`BaseModelOutputWithPooling` whose `pooler_output` holds it). The full `openai/clip-vit-base-patch32`
checkpoint loads directly: the text tower's weights are ignored. Preprocessing reproduces
`CLIPImageProcessor` (bicubic resize of the shorter side to 224, center crop 224, rescale 1/255, CLIP
mean/std): Pillow's resize and crop (`resize_center_crop`), then the normalisation in torch.
"""

from __future__ import annotations

import torch

from ise.encoders.base import TorchVideoEncoder, load_hf_model

__all__ = ["CLIP_MEAN", "CLIP_STD", "DEFAULT_WEIGHTS", "ClipEncoder", "how_to"]

DEFAULT_WEIGHTS = "openai/clip-vit-base-patch32"
CLIP_MEAN = (0.48145466, 0.4578275, 0.40821073)
CLIP_STD = (0.26862954, 0.26130258, 0.27577711)


def how_to() -> str:
    """How to obtain CLIP weights for an offline machine."""
    return (
        "To get the CLIP weights, on a machine with internet run\n"
        "  python -c \"from transformers import CLIPVisionModelWithProjection as M; "
        f"M.from_pretrained('{DEFAULT_WEIGHTS}').save_pretrained('weights/clip-vit-base-patch32')\"\n"
        "copy the folder weights/clip-vit-base-patch32 here and set `encode.weights: weights/clip-vit-base-patch32` "
        f"in params.yaml (or run `hf download {DEFAULT_WEIGHTS}` (formerly `huggingface-cli download`) to fill "
        "the Hugging Face cache and keep the hub id; or pass allow_download=True where the Hub is reachable)."
    )


class ClipEncoder(TorchVideoEncoder):
    """CLIP image embeddings (projected, not L2-normalised) of each frame; compared with cosine similarity."""

    name = "clip"
    distance = "cosine"
    resize = 224
    crop = 224
    resample = "bicubic"
    mean = CLIP_MEAN
    std = CLIP_STD

    def __init__(self, model: torch.nn.Module, *, device: str = "cpu", batch_size: int = 32) -> None:
        super().__init__(model, model.config.projection_dim, device=device, batch_size=batch_size)

    @classmethod
    def from_pretrained(cls, weights: str | None = None, *, device: str = "cpu", batch_size: int = 32,
                        allow_download: bool = False) -> ClipEncoder:
        """Load `CLIPVisionModelWithProjection` from a folder or hub id (default `openai/clip-vit-base-patch32`)."""
        from transformers import CLIPVisionModelWithProjection

        weights = weights or DEFAULT_WEIGHTS
        model = load_hf_model(CLIPVisionModelWithProjection, weights, encoder=cls.name,
                              allow_download=allow_download, how_to=how_to())
        return cls(model, device=device, batch_size=batch_size)

    def forward(self, pixel_values: torch.Tensor) -> torch.Tensor:
        return self.model(pixel_values=pixel_values).image_embeds
