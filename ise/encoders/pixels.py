"""`pixels`: the offline default context encoder — each frame area-averaged to 16 × 16 RGB.

Needs no weights and no torch. Feature of one frame: the 16 × 16 × 3 block means scaled to [0, 1],
flattened row-major (row, column, channel) → frame_dim 768; a video gives 8 · 768 = 6144 values, the
same size as dinov2's. Retrieval compares these with L2 (like the raw-pixel kernel of design §2).
"""

from __future__ import annotations

import numpy as np

from ise.encoders.base import VideoEncoder

__all__ = ["GRID", "PixelsEncoder"]

GRID = 16
"""Side of the downsampled frame, in pixels."""


class PixelsEncoder(VideoEncoder):
    """Area-downsampled raw pixels (16 × 16 × 3, values in [0, 1]) per frame."""

    name = "pixels"
    distance = "l2"

    def __init__(self, batch_size: int = 32) -> None:
        super().__init__(GRID * GRID * 3, batch_size)

    def _encode_batch(self, frames: np.ndarray) -> np.ndarray:
        b, h, w, _ = frames.shape
        if h % GRID == 0 and w % GRID == 0:
            # Exact block means (what INTER_AREA computes for integer factors), in float64.
            blocks = frames.reshape(b, GRID, h // GRID, GRID, w // GRID, 3)
            small = blocks.mean(axis=(2, 4), dtype=np.float64) / 255.0
        else:
            import cv2

            small = np.stack([cv2.resize(f.astype(np.float32), (GRID, GRID), interpolation=cv2.INTER_AREA)
                              for f in frames]).astype(np.float64) / 255.0
        return small.reshape(b, -1).astype(np.float32)
