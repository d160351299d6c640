"""Context encoders E (design §2): uint8 videos `(N, F, H, W, 3)` → float32 features `(N, F · frame_dim)`, F = 8.

Public API (the rest of the pipeline relies on these names):

- ``ENCODERS``: the encoder names, ``("pixels", "dinov2", "clip", "r3m")``.
- ``make_encoder(name, weights=None, device="cpu", batch_size=32, allow_download=False)`` → ``VideoEncoder``
  with ``name``, ``frame_dim``, ``distance`` ("cosine" | "l2") and ``encode(videos)``.
- ``subsample_indices(length, n=8)`` / ``subsample(frames, n=8)``: the 8 frames a video is encoded from.
- ``WeightsNotFoundError`` (a ``FileNotFoundError``): pretrained weights are not available offline.

| name | model | frame_dim | distance | weights |
|---|---|---|---|---|
| ``pixels`` | 16 × 16 area-averaged RGB in [0, 1] | 768 | l2 | none (offline default) |
| ``dinov2`` | ``Dinov2Model`` ``pooler_output`` | hidden_size (768) | cosine | folder or hub id, default ``facebook/dinov2-base`` |
| ``clip`` | ``CLIPVisionModelWithProjection`` ``image_embeds`` | projection_dim (512) | cosine | folder or hub id, default ``openai/clip-vit-base-patch32`` |
| ``r3m`` | R3M ResNet-50 | 32 · width (2048) | l2 | path of ``r3m_50/model.pt`` (required) |

Importing this package is cheap: torch and transformers load in ``make_encoder``. Missing weights are an
error (``WeightsNotFoundError``), never a silent fallback to another encoder.
"""

from __future__ import annotations

from typing import Final

from ise.encoders.base import (
    N_FRAMES,
    Distance,
    VideoEncoder,
    WeightsNotFoundError,
    check_videos,
    subsample,
    subsample_indices,
)
from ise.encoders.pixels import PixelsEncoder

__all__ = [
    "ENCODERS",
    "N_FRAMES",
    "Distance",
    "VideoEncoder",
    "WeightsNotFoundError",
    "check_videos",
    "make_encoder",
    "subsample",
    "subsample_indices",
]

ENCODERS: Final[tuple[str, ...]] = ("pixels", "dinov2", "clip", "r3m")


def make_encoder(name: str, *, weights: str | None = None, device: str = "cpu", batch_size: int = 32,
                 allow_download: bool = False) -> VideoEncoder:
    """Build the encoder `name`.

    Args:
        name: one of `ENCODERS`.
        weights: dinov2/clip: a `save_pretrained` folder or a Hugging Face hub id (None = the default id,
            looked up in the local cache); r3m: path of the R3M checkpoint file (required); pixels: must
            be None.
        device: torch device of the model (ignored by `pixels`, which runs in numpy).
        batch_size: frames per forward pass.
        allow_download: let transformers download a hub id that is not cached (off by default, so an
            offline run never touches the network).

    Raises:
        ValueError: unknown `name`, or `weights` given for `pixels`.
        WeightsNotFoundError: the weights are not available; the message says how to get them.
    """
    if name not in ENCODERS:
        raise ValueError(f"unknown encoder {name!r}; valid encoders: {', '.join(ENCODERS)}")
    if name == "pixels":
        if weights is not None:
            raise ValueError(f"encoder 'pixels' takes no weights, got weights={weights!r}")
        return PixelsEncoder(batch_size=batch_size)
    if name == "dinov2":
        from ise.encoders.dinov2 import Dinov2Encoder

        return Dinov2Encoder.from_pretrained(weights, device=device, batch_size=batch_size,
                                             allow_download=allow_download)
    if name == "clip":
        from ise.encoders.clip import ClipEncoder

        return ClipEncoder.from_pretrained(weights, device=device, batch_size=batch_size,
                                           allow_download=allow_download)
    from ise.encoders.r3m import R3MEncoder

    return R3MEncoder.from_checkpoint(weights, device=device, batch_size=batch_size)
