"""The context encoder E of design §2: videos → one flat feature vector per video.

Layout (design §S rule 7): an encoder takes uint8 videos `(N, F, H, W, 3)` (RGB; F = `N_FRAMES` = 8 frames
already subsampled with `subsample` in this pipeline, any F ≥ 1 accepted) and returns float32
`(N, F · frame_dim)`: the per-frame features concatenated frame-major, i.e.
`out.reshape(N, F, frame_dim)[:, f]` is frame f (design §A4 "Output").

This module is cheap to import: torch, transformers and Pillow are imported inside the functions that need them.
"""

from __future__ import annotations

import abc
import logging
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np
from einops import rearrange
from tqdm import tqdm

if TYPE_CHECKING:
    import torch

__all__ = [
    "N_FRAMES",
    "Distance",
    "TorchVideoEncoder",
    "VideoEncoder",
    "WeightsNotFoundError",
    "check_videos",
    "load_hf_model",
    "resize_center_crop",
    "subsample",
    "subsample_indices",
]

log = logging.getLogger(__name__)

N_FRAMES = 8
"""Frames per video fed to the encoder (design §2, F = 8)."""

Distance = Literal["cosine", "l2"]
"""How retrieval compares features (design §A6): cosine for dinov2/clip, (negative) L2 for pixels/r3m."""


class WeightsNotFoundError(FileNotFoundError):
    """An encoder's pretrained weights are not available locally (and downloading was not allowed).

    The message names the encoder, the path or hub id tried and how to obtain the weights.
    """


# --- frame subsampling -----------------------------------------------------------------------------


def subsample_indices(length: int, n: int = N_FRAMES) -> np.ndarray:
    """Indices of `n` frames spread uniformly over a video of `length` frames, first and last included.

    Index i (0 ≤ i < n) is floor(i · (L − 1) / (n − 1)), computed in integers. This is the rule of the
    reference `extract_features.py` (design §A4: floor(i·(L−1)/7) for i < 7, plus L − 1, which is the
    same formula at i = 7). The reference's online path (`sample_n_frames`, floor(i·L/7) plus the last
    frame) differs slightly (design §A12 item 13); this pipeline uses this one rule for dataset videos
    and online queries alike, so both are encoded identically. For L < n indices repeat.

    Args:
        length: number of frames L of the video, ≥ 1.
        n: number of frames to keep, ≥ 2.

    Returns:
        int64 array of shape (n,), non-decreasing, from 0 to L − 1.
    """
    length, n = int(length), int(n)
    if length < 1:
        raise ValueError(f"subsample_indices: length must be >= 1, got {length}")
    if n < 2:
        raise ValueError(f"subsample_indices: n must be >= 2 (first and last frame), got {n}")
    i = np.arange(n, dtype=np.int64)
    return (i * (length - 1)) // (n - 1)


def subsample(frames: np.ndarray, n: int = N_FRAMES) -> np.ndarray:
    """Keep `n` frames of a video `(T, H, W, 3)` at `subsample_indices(T, n)`; returns `(n, H, W, 3)`."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"subsample: frames must be (T, H, W, 3), got shape {frames.shape}")
    return frames[subsample_indices(frames.shape[0], n)]


# --- encoder interface -----------------------------------------------------------------------------


def _check_uint8(x: Any, where: str, layout: str) -> np.ndarray:
    if not isinstance(x, np.ndarray):
        raise TypeError(f"{where}: expected a numpy uint8 array {layout}, got {type(x).__name__}")
    if x.dtype != np.uint8:
        raise TypeError(f"{where}: expected uint8 RGB values in [0, 255] {layout}, got dtype {x.dtype} "
                        f"(shape {x.shape})")
    return x


def check_videos(videos: Any, where: str = "encode", n_frames: int | None = None) -> np.ndarray:
    """Check that `videos` is a uint8 ndarray `(N, F, H, W, 3)` (F = `n_frames` if given) and return it.

    Raises:
        TypeError: not an ndarray, or not uint8.
        ValueError: wrong shape.
    """
    layout = f"(N, {'F' if n_frames is None else n_frames}, H, W, 3)"
    videos = _check_uint8(videos, where, layout)
    if videos.ndim != 5 or videos.shape[-1] != 3 or 0 in videos.shape[1:4] \
            or (n_frames is not None and videos.shape[1] != n_frames):
        hint = " (subsample each video with ise.encoders.subsample first)" if videos.ndim == 4 else ""
        raise ValueError(f"{where}: videos must have shape {layout}, got {videos.shape}{hint}")
    return videos


class VideoEncoder(abc.ABC):
    """Per-frame image encoder applied to videos of F (= `N_FRAMES` = 8) frames.

    Attributes:
        name: encoder name (one of `ise.encoders.ENCODERS`).
        frame_dim: feature size of one frame; a video's feature has `F · frame_dim` entries.
        distance: the distance retrieval uses on these features (design §A6).
        batch_size: frames processed per forward pass.
    """

    name: ClassVar[str]
    distance: ClassVar[Distance]
    frame_dim: int
    batch_size: int

    def __init__(self, frame_dim: int, batch_size: int = 32) -> None:
        if int(batch_size) < 1:
            raise ValueError(f"{self.name}: batch_size must be >= 1, got {batch_size}")
        self.frame_dim = int(frame_dim)
        self.batch_size = int(batch_size)

    def encode(self, videos: np.ndarray, *, progress: bool = False) -> np.ndarray:
        """Encode videos.

        Args:
            videos: uint8 RGB `(N, F, H, W, 3)`; the pipeline uses F = `N_FRAMES` = 8 (`subsample`).
            progress: show a progress bar over frame batches.

        Returns:
            float32 `(N, F · frame_dim)`, per-frame features concatenated frame-major.
        """
        videos = check_videos(videos, f"{self.name}.encode")
        n, f = videos.shape[:2]
        feats = self._encode_all(rearrange(videos, "n f h w c -> (n f) h w c"), progress)
        return rearrange(feats, "(n f) d -> n (f d)", n=n, f=f)

    def encode_frames(self, frames: np.ndarray) -> np.ndarray:
        """Encode single frames: uint8 `(B, H, W, 3)` → float32 `(B, frame_dim)`."""
        where = f"{self.name}.encode_frames"
        frames = _check_uint8(frames, where, "(B, H, W, 3)")
        if frames.ndim != 4 or frames.shape[-1] != 3 or 0 in frames.shape[1:3]:
            raise ValueError(f"{where}: frames must have shape (B, H, W, 3), got {frames.shape}")
        return self._encode_all(frames, progress=False)

    def _encode_all(self, frames: np.ndarray, progress: bool) -> np.ndarray:
        out = np.empty((frames.shape[0], self.frame_dim), dtype=np.float32)
        starts = range(0, frames.shape[0], self.batch_size)
        if progress:
            starts = tqdm(starts, desc=f"encode[{self.name}]", unit="batch")
        for s in starts:
            batch = frames[s:s + self.batch_size]
            feats = self._encode_batch(np.ascontiguousarray(batch))
            if feats.shape != (batch.shape[0], self.frame_dim):
                raise RuntimeError(f"{self.name}: expected features {(batch.shape[0], self.frame_dim)}, "
                                   f"got {feats.shape}")
            out[s:s + batch.shape[0]] = feats
        return out

    @abc.abstractmethod
    def _encode_batch(self, frames: np.ndarray) -> np.ndarray:
        """uint8 `(B, H, W, 3)` (B ≤ batch_size) → float32 `(B, frame_dim)`."""

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r}, frame_dim={self.frame_dim}, distance={self.distance!r})"


# --- torch encoders --------------------------------------------------------------------------------


def resize_center_crop(frames: np.ndarray, resize: int, crop: int,
                       resample: Literal["bicubic", "bilinear"] = "bicubic") -> np.ndarray:
    """Pillow's "resize the shorter side, then center crop" of uint8 frames.

    The Hugging Face image processors (PIL backend, the default when the reference code ran) and the
    torchvision `Resize` of the reference's R3M path resize uint8 PIL images; this calls Pillow the same
    way, so the values are theirs exactly (`torch.nn.functional.interpolate(antialias=True)` uses the
    same filters but rounds differently: up to 2 grey levels off, 10 % of pixels off by 1 for bilinear).

    Args:
        frames: uint8 `(B, H, W, 3)`.
        resize: target length of the shorter side; the longer side becomes int(resize · long / short),
            as in `transformers.image_transforms.get_resize_output_image_size`.
        crop: side of the centred square crop (≤ resize); offsets `(size − crop) // 2` as in
            `transformers.image_transforms.center_crop`.
        resample: PIL filter: "bicubic" (HF processors of DINOv2 and CLIP) or "bilinear" (torchvision
            `Resize` on PIL images, R3M).

    Returns:
        uint8 `(B, crop, crop, 3)`.
    """
    from PIL import Image

    frames = _check_uint8(frames, "resize_center_crop", "(B, H, W, 3)")
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"resize_center_crop: frames must have shape (B, H, W, 3), got {frames.shape}")
    h, w = frames.shape[1:3]
    if h <= w:
        new_h, new_w = resize, int(resize * w / h)
    else:
        new_h, new_w = int(resize * h / w), resize
    if crop > min(new_h, new_w):
        raise ValueError(f"resize_center_crop: crop {crop} larger than the resized image {new_h}x{new_w}")
    filt = {"bicubic": Image.Resampling.BICUBIC, "bilinear": Image.Resampling.BILINEAR}[resample]
    top, left = (new_h - crop) // 2, (new_w - crop) // 2
    box = (left, top, left + crop, top + crop)
    return np.stack([np.asarray(Image.fromarray(f).resize((new_w, new_h), filt).crop(box)) for f in frames])


class TorchVideoEncoder(VideoEncoder):
    """A torch model applied to each frame after `resize_center_crop` (and optional normalisation).

    `preprocess` turns uint8 frames into the model's input tensor; `forward` maps that input to
    `(B, frame_dim)` features. `_encode_batch` runs both under `torch.inference_mode()` on `device`.
    """

    resize: ClassVar[int] = 224
    crop: ClassVar[int] = 224
    resample: ClassVar[Literal["bicubic", "bilinear"]] = "bicubic"
    mean: ClassVar[tuple[float, float, float] | None] = None
    """Per-channel mean of `x / 255`, or None to hand the model [0, 255] values (R3M normalises itself)."""
    std: ClassVar[tuple[float, float, float] | None] = None

    def __init__(self, model: torch.nn.Module, frame_dim: int, *, device: str = "cpu", batch_size: int = 32) -> None:
        import torch

        super().__init__(frame_dim, batch_size)
        self.device = torch.device(device)
        self.model = model.to(self.device).eval()

    def preprocess(self, frames: np.ndarray) -> torch.Tensor:
        """uint8 `(B, H, W, 3)` → float32 `(B, 3, crop, crop)` on `device`: Pillow's resize + center crop
        (`resize_center_crop`), then `(x / 255 − mean) / std` if the encoder has a mean, else [0, 255]."""
        import torch

        x = resize_center_crop(np.ascontiguousarray(frames), self.resize, self.crop, self.resample)
        x = rearrange(torch.from_numpy(x).to(self.device), "b h w c -> b c h w").float()
        if self.mean is not None:
            mean = torch.tensor(self.mean, device=self.device).view(1, 3, 1, 1)
            std = torch.tensor(self.std, device=self.device).view(1, 3, 1, 1)
            x = (x / 255.0 - mean) / std
        return x.contiguous()

    @abc.abstractmethod
    def forward(self, pixel_values: torch.Tensor) -> torch.Tensor:
        """Preprocessed `(B, 3, crop, crop)` → `(B, frame_dim)`."""

    def _encode_batch(self, frames: np.ndarray) -> np.ndarray:
        import torch

        with torch.inference_mode():
            feats = self.forward(self.preprocess(frames))
        return feats.float().cpu().numpy()


def load_hf_model(model_cls: Any, weights: str, *, encoder: str, allow_download: bool, how_to: str) -> Any:
    """Load a transformers model from a local `save_pretrained` folder or a hub id, in float32, eval mode.

    Offline by default: `local_files_only=not allow_download`, so a hub id is looked up in the local
    Hugging Face cache only. A model that would need random initialisation of any weight (e.g. a folder of
    another architecture) is an error, not a warning.

    Raises:
        WeightsNotFoundError: no such folder and not in the cache (or the download failed); the message
            includes `how_to`.
        ValueError: the weights load but do not fit `model_cls` (missing keys).
    """
    import torch

    local = Path(weights).expanduser()
    source = str(local) if local.exists() else weights
    try:
        model, info = model_cls.from_pretrained(source, local_files_only=not allow_download,
                                                dtype=torch.float32, output_loading_info=True)
    except (OSError, ValueError) as e:  # missing file/folder, not cached, offline, invalid repo id
        if local.exists():
            where = f"folder {str(local)!r} exists but is not a saved {model_cls.__name__} ({e.__class__.__name__}: {e})"
        elif allow_download:
            where = f"no local folder {str(local)!r}, and downloading hub id {weights!r} failed ({e.__class__.__name__}: {e})"
        else:
            where = (f"no local folder {str(local)!r}, and hub id {weights!r} is not in the local Hugging Face cache "
                     f"(downloads are off: allow_download=False)")
        raise WeightsNotFoundError(f"{encoder}: cannot load weights {weights!r}: {where}.\n{how_to}") from e
    missing = list(info.get("missing_keys", [])) + [k for k, *_ in info.get("mismatched_keys", [])]
    if missing:
        raise ValueError(f"{encoder}: weights {weights!r} do not fit {model_cls.__name__}: {len(missing)} weights "
                         f"missing or mismatched (e.g. {missing[:3]}); point `weights` at a {model_cls.__name__} "
                         f"checkpoint.\n{how_to}")
    log.info("%s: loaded %s from %s", encoder, model_cls.__name__, source)
    return model.eval()
