"""Encoders: the shared contract, pixels values, the HF/R3M encoders on tiny random weights, error paths.

Fast (no network, no real weights): tiny models are built and saved in `conftest.py`.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from ise.encoders import (
    ENCODERS,
    N_FRAMES,
    WeightsNotFoundError,
    make_encoder,
    subsample,
    subsample_indices,
)

# --- package and helpers ---------------------------------------------------------------------------


def test_import_is_cheap():
    code = ("import sys, ise.encoders; heavy = [m for m in ('torch', 'transformers', 'cv2') if m in sys.modules]; "
            "assert not heavy, heavy")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_unknown_encoder_lists_valid_names():
    with pytest.raises(ValueError, match="'dino'") as e:
        make_encoder("dino")
    for name in ENCODERS:
        assert name in str(e.value)
    assert ENCODERS == ("pixels", "dinov2", "clip", "r3m")


def test_subsample_indices_rule():
    assert subsample_indices(100).tolist() == [0, 14, 28, 42, 56, 70, 84, 99]
    assert subsample_indices(8).tolist() == list(range(8))
    assert subsample_indices(1).tolist() == [0] * 8
    assert subsample_indices(3).tolist() == [0, 0, 0, 0, 1, 1, 1, 2]  # repeats when L < n
    for length in range(1, 300):  # design §A4 extract_features: floor(i(L-1)/7), i < 7, plus L-1
        ref = [int(np.floor(i * (length - 1) / 7)) for i in range(7)] + [length - 1]
        assert subsample_indices(length).tolist() == ref
    assert subsample_indices(10, n=3).tolist() == [0, 4, 9]
    with pytest.raises(ValueError, match="length"):
        subsample_indices(0)
    with pytest.raises(ValueError, match="n must be"):
        subsample_indices(10, n=1)


def test_subsample_frames():
    frames = np.arange(20, dtype=np.uint8)[:, None, None, None] * np.ones((1, 4, 5, 3), np.uint8)
    out = subsample(frames)
    assert out.shape == (8, 4, 5, 3)
    assert out[:, 0, 0, 0].tolist() == subsample_indices(20).tolist()
    with pytest.raises(ValueError, match=r"\(T, H, W, 3\)"):
        subsample(frames[..., 0])


@pytest.mark.parametrize(("bad", "err", "match"), [
    (np.zeros((2, 8, 16, 16, 3), np.float32), TypeError, "uint8"),
    ([[0]], TypeError, "numpy"),
    (np.zeros((8, 16, 16, 3), np.uint8), ValueError, r"\(N, F, H, W, 3\).*subsample"),
    (np.zeros((2, 0, 16, 16, 3), np.uint8), ValueError, "shape"),
    (np.zeros((2, 8, 16, 16, 4), np.uint8), ValueError, r"got \(2, 8, 16, 16, 4\)"),
    (np.zeros((2, 8, 0, 16, 3), np.uint8), ValueError, "shape"),
])
def test_encode_checks_input(bad, err, match):
    enc = make_encoder("pixels")
    with pytest.raises(err, match=match):
        enc.encode(bad)


def test_encode_frames_checks_input():
    enc = make_encoder("pixels")
    with pytest.raises(TypeError, match="uint8"):
        enc.encode_frames(np.zeros((2, 16, 16, 3), np.float64))
    with pytest.raises(ValueError, match=r"\(B, H, W, 3\)"):
        enc.encode_frames(np.zeros((2, 8, 16, 16, 3), np.uint8))


# --- pixels ----------------------------------------------------------------------------------------


def test_pixels_constant_colour_exact():
    enc = make_encoder("pixels")
    assert (enc.name, enc.frame_dim, enc.distance) == ("pixels", 768, "l2")
    video = np.empty((1, 8, 64, 48, 3), np.uint8)
    video[...] = (10, 128, 255)
    out = enc.encode(video)
    assert out.shape == (1, 8 * 768) and out.dtype == np.float32
    expected = np.tile(np.array([10, 128, 255], np.float64) / 255.0, 8 * 256).astype(np.float32)
    np.testing.assert_array_equal(out[0], expected)
    assert enc.encode(video[:0]).shape == (0, 8 * 768)
    assert enc.encode(video[:, :3]).shape == (1, 3 * 768)  # F other than 8: (N, F · frame_dim)


def test_pixels_layout_frame_major_row_major():
    enc = make_encoder("pixels")
    video = np.zeros((2, 8, 32, 32, 3), np.uint8)
    for f in range(8):
        video[0, f] = 10 * f  # frame f is constant 10·f
    video[1, :, :2, 2:4, 1] = 200  # block (row 0, column 1), green channel, every frame
    out = enc.encode(video).reshape(2, 8, 16, 16, 3)
    for f in range(8):
        np.testing.assert_array_equal(out[0, f], np.float32(10 * f / 255))
    assert out[1, :, 0, 1, 1].tolist() == [np.float32(200 / 255)] * 8
    out[1, :, 0, 1, 1] = 0
    assert not out[1].any()
    # block means of a 2×2 pattern are exact
    video = np.zeros((1, 8, 32, 32, 3), np.uint8)
    video[0, :, 0, 0] = 255
    assert enc.encode(video).reshape(8, 16, 16, 3)[0, 0, 0, 0] == np.float32(255 / 4 / 255)


def test_pixels_non_divisible_size_uses_area_interpolation():
    enc = make_encoder("pixels", batch_size=5)
    video = np.full((1, 8, 100, 70, 3), 77, np.uint8)
    np.testing.assert_allclose(enc.encode(video), 77 / 255, rtol=1e-6)
    ramp = np.broadcast_to(np.linspace(0, 255, 100).astype(np.uint8)[:, None, None], (100, 70, 3))
    out = enc.encode(np.broadcast_to(ramp, (1, 8, 100, 70, 3)).copy()).reshape(8, 16, 16, 3)
    assert np.all(np.diff(out[0, :, 0, 0]) > 0)  # rows average to an increasing ramp


def test_pixels_rejects_weights():
    with pytest.raises(ValueError, match="no weights"):
        make_encoder("pixels", weights="weights/x")


# --- preprocessing (pinned against the HF / PIL reference implementations) -------------------------


@pytest.mark.parametrize("resample", ["bicubic", "bilinear"])
@pytest.mark.parametrize(("shape", "resize", "crop"), [((128, 128), 224, 224), ((128, 128), 256, 224),
                                                       ((64, 64), 224, 200), ((120, 160), 256, 224),
                                                       ((160, 120), 224, 224), ((480, 640), 224, 200)])
def test_resize_center_crop_is_the_hf_resize_and_center_crop(shape, resize, crop, resample):
    """Against transformers' own size rule, resize and center crop (which the HF processors run): the
    shorter side, the rounding of the longer one and the crop offsets, for landscape and portrait."""
    from transformers.image_transforms import center_crop, get_resize_output_image_size, resize as hf_resize
    from transformers.image_utils import ChannelDimension, PILImageResampling

    from ise.encoders.base import resize_center_crop

    frames = np.random.default_rng(4).integers(0, 256, size=(2, *shape, 3), dtype=np.uint8)
    fmt = {"input_data_format": ChannelDimension.LAST}
    size = get_resize_output_image_size(frames[0], resize, default_to_square=False, **fmt)
    filt = {"bicubic": PILImageResampling.BICUBIC, "bilinear": PILImageResampling.BILINEAR}[resample]
    ref = np.stack([center_crop(hf_resize(f, size, filt, **fmt), (crop, crop), **fmt) for f in frames])
    mine = resize_center_crop(frames, resize, crop, resample)
    assert mine.dtype == np.uint8 and mine.shape == (2, crop, crop, 3)
    np.testing.assert_array_equal(mine, ref)


def test_resize_center_crop_rejects_bad_input():
    from ise.encoders.base import resize_center_crop

    frames = np.zeros((1, 64, 48, 3), np.uint8)
    with pytest.raises(TypeError, match="uint8"):
        resize_center_crop(frames.astype(np.float32), 224, 224)
    with pytest.raises(ValueError, match=r"\(B, H, W, 3\)"):
        resize_center_crop(frames[0], 224, 224)
    with pytest.raises(ValueError, match="crop 240 larger than the resized image 298x224"):
        resize_center_crop(frames, 224, 240)


@pytest.mark.parametrize("shape", [(128, 128), (120, 160)])
def test_preprocessing_matches_hf_pil_processors(shape):
    pytest.importorskip("PIL")
    import torch
    from transformers.models.bit.image_processing_pil_bit import BitImageProcessorPil
    from transformers.models.clip.image_processing_pil_clip import CLIPImageProcessorPil

    from ise.encoders.clip import ClipEncoder
    from ise.encoders.dinov2 import IMAGENET_MEAN, IMAGENET_STD, Dinov2Encoder

    frames = np.random.default_rng(3).integers(0, 256, size=(2, *shape, 3), dtype=np.uint8)
    # facebook/dinov2-base preprocessor_config.json: shortest edge 256, crop 224, bicubic, ImageNet mean/std
    dino_proc = BitImageProcessorPil(size={"shortest_edge": 256}, crop_size={"height": 224, "width": 224},
                                     image_mean=list(IMAGENET_MEAN), image_std=list(IMAGENET_STD))
    for cls, proc in [(Dinov2Encoder, dino_proc), (ClipEncoder, CLIPImageProcessorPil())]:
        ref = proc(images=list(frames), return_tensors="pt")["pixel_values"].numpy()
        enc = cls.__new__(cls)  # preprocess needs only the device, not a model
        enc.device = torch.device("cpu")
        mine = enc.preprocess(frames).numpy()
        assert mine.shape == ref.shape == (2, 3, 224, 224)
        np.testing.assert_allclose(mine, ref, rtol=0, atol=1e-5, err_msg=cls.name)


# --- HF encoders -----------------------------------------------------------------------------------


def _check_features(enc, videos, frame_dim):
    out = enc.encode(videos[:2])
    assert out.shape == (2, N_FRAMES * frame_dim) and out.dtype == np.float32
    assert np.isfinite(out).all()
    np.testing.assert_array_equal(enc.encode(videos[:2]), out)  # deterministic
    assert not np.allclose(out[0], out[1])  # different videos → different features
    per_frame = out.reshape(2, N_FRAMES, frame_dim)
    for f in (0, 5):  # frame-major concatenation
        np.testing.assert_allclose(per_frame[:, f], enc.encode_frames(videos[:2, f]), rtol=1e-5, atol=1e-5)
    assert not np.allclose(per_frame[0, 0], per_frame[0, 1])
    return out


def test_dinov2_pooler_output_of_preprocessed_frames(dinov2_dir, videos):
    import torch
    from transformers import Dinov2Model

    enc = make_encoder("dinov2", weights=str(dinov2_dir), batch_size=5)
    assert (enc.name, enc.frame_dim, enc.distance) == ("dinov2", 32, "cosine")
    out = _check_features(enc, videos, 32)
    model = Dinov2Model.from_pretrained(dinov2_dir).eval()
    frames = videos[:2].reshape(-1, 64, 64, 3)
    with torch.no_grad():
        hf = model(pixel_values=enc.preprocess(frames))
    assert torch.equal(hf.pooler_output, hf.last_hidden_state[:, 0])  # CLS after the final LayerNorm
    np.testing.assert_allclose(out, hf.pooler_output.numpy().reshape(2, -1), rtol=1e-5, atol=1e-5)
    # batch size does not change the result
    big = make_encoder("dinov2", weights=str(dinov2_dir), batch_size=64)
    np.testing.assert_allclose(big.encode(videos[:2]), out, rtol=1e-5, atol=1e-5)


def test_dinov2_loads_legacy_key_names(dinov2_dir, tmp_path, videos):
    """facebook/dinov2-base on the Hub uses transformers-4 names (`attention.attention.query`, ...)."""
    import shutil

    from safetensors.torch import load_file, save_file

    legacy = tmp_path / "legacy"
    shutil.copytree(dinov2_dir, legacy)
    state = load_file(legacy / "model.safetensors")
    renames = {"attention.q_proj": "attention.attention.query", "attention.k_proj": "attention.attention.key",
               "attention.v_proj": "attention.attention.value", "attention.o_proj": "attention.output.dense"}
    old = {}
    for k, v in state.items():
        for new, before in renames.items():
            k = k.replace(new, before)
        old[k] = v
    assert any("attention.attention.query" in k for k in old)
    save_file(old, legacy / "model.safetensors", metadata={"format": "pt"})
    a = make_encoder("dinov2", weights=str(dinov2_dir)).encode(videos[:1])
    b = make_encoder("dinov2", weights=str(legacy)).encode(videos[:1])
    np.testing.assert_array_equal(a, b)


def test_clip_image_embeds_of_preprocessed_frames(clip_dir, videos):
    import torch
    from transformers import CLIPVisionModelWithProjection

    enc = make_encoder("clip", weights=str(clip_dir))
    assert (enc.name, enc.frame_dim, enc.distance) == ("clip", 16, "cosine")
    out = _check_features(enc, videos, 16)
    model = CLIPVisionModelWithProjection.from_pretrained(clip_dir).eval()
    with torch.no_grad():
        hf = model(pixel_values=enc.preprocess(videos[:2].reshape(-1, 64, 64, 3))).image_embeds
    np.testing.assert_allclose(out, hf.numpy().reshape(2, -1), rtol=1e-5, atol=1e-5)


def test_clip_loads_full_clip_checkpoint(tmp_path, videos, tiny_vit):
    """openai/clip-vit-base-patch32 is a full `CLIPModel`: the vision tower loads, = get_image_features."""
    import torch
    from transformers import CLIPConfig, CLIPModel

    torch.manual_seed(5)
    text = dict(hidden_size=32, intermediate_size=64, num_hidden_layers=1, num_attention_heads=2,
                vocab_size=64, max_position_embeddings=16, bos_token_id=0, eos_token_id=1, pad_token_id=1)
    vision = dict(patch_size=32, projection_dim=16, **tiny_vit)  # CLIPVisionConfig default 512 = ViT-B/32
    full = CLIPModel(CLIPConfig(text_config=text, vision_config=vision,
                                projection_dim=16)).eval()
    full.save_pretrained(tmp_path)
    enc = make_encoder("clip", weights=str(tmp_path))
    frames = videos[0]
    with torch.no_grad():
        ref = full.get_image_features(pixel_values=enc.preprocess(frames))
    ref = getattr(ref, "pooler_output", ref)  # transformers 5 returns a ModelOutput, 4 a tensor
    np.testing.assert_allclose(enc.encode_frames(frames), ref.numpy(), rtol=1e-5, atol=1e-5)


# --- R3M -------------------------------------------------------------------------------------------


def test_r3m_features_and_scale(r3m_ckpt, videos):
    import torch

    from ise.encoders.dinov2 import IMAGENET_MEAN, IMAGENET_STD
    from ise.encoders.r3m import load_r3m_checkpoint

    enc = make_encoder("r3m", weights=str(r3m_ckpt), batch_size=6)
    assert (enc.name, enc.frame_dim, enc.distance) == ("r3m", 256, "l2")  # 32 · width
    out = _check_features(enc, videos, 256)
    frames = videos[:2].reshape(-1, 64, 64, 3)
    x = enc.preprocess(frames)
    assert x.shape == (16, 3, 224, 224) and x.max() > 200  # R3M gets [0, 255], not [0, 1]
    net = load_r3m_checkpoint(r3m_ckpt).eval()
    mean, std = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1), torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)
    with torch.no_grad():
        ref = net((x / 255 - mean) / std)
    np.testing.assert_allclose(out, ref.numpy().reshape(2, -1), rtol=1e-5, atol=1e-5)


def test_resnet50_matches_torchvision_layout():
    from ise.encoders.resnet import ResNet

    net = ResNet()  # torchvision resnet50 without fc: 23,508,032 parameters, 318 state-dict entries
    assert sum(p.numel() for p in net.parameters()) == 23_508_032
    keys = net.state_dict()
    assert len(keys) == 318 and net.out_dim == 2048
    assert {"conv1.weight", "layer1.0.downsample.0.weight", "layer4.2.bn3.running_var"} <= set(keys)
    assert keys["layer2.0.conv2.weight"].shape == (128, 128, 3, 3)  # v1.5: stride on the 3×3


def _save(path, state, config=None):
    import torch

    ckpt = {"r3m": state}
    if config is not None:
        ckpt["config"] = config
    torch.save(ckpt, path)
    return str(path)


def test_r3m_strict_loading(r3m_ckpt, tmp_path):
    import torch

    ckpt = torch.load(r3m_ckpt, weights_only=True)
    state, config = ckpt["r3m"], ckpt["config"]
    missing = {k: v for k, v in state.items() if k != "module.convnet.layer3.0.bn2.weight"}
    with pytest.raises(ValueError, match="Missing key"):
        make_encoder("r3m", weights=_save(tmp_path / "missing.pt", missing, config))
    extra = {**state, "module.convnet.fc.weight": torch.zeros(1000, 256)}
    with pytest.raises(ValueError, match="Unexpected key"):
        make_encoder("r3m", weights=_save(tmp_path / "extra.pt", extra, config))
    with pytest.raises(ValueError, match="size mismatch|Missing key"):  # tiny weights, resnet50 defaults
        make_encoder("r3m", weights=_save(tmp_path / "noconfig.pt", state))
    with pytest.raises(ValueError, match="no convnet weights"):
        make_encoder("r3m", weights=_save(tmp_path / "lang.pt", {"module.lang_enc.w": torch.zeros(1)}))
    with pytest.raises(ValueError, match="unknown checkpoint config"):
        make_encoder("r3m", weights=_save(tmp_path / "cfg.pt", state, {**config, "depth": 3}))
    torch.save({"model": state}, tmp_path / "other.pt")
    with pytest.raises(ValueError, match="expected a dict with key 'r3m'"):
        make_encoder("r3m", weights=str(tmp_path / "other.pt"))
    (tmp_path / "garbage.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="cannot read"):
        make_encoder("r3m", weights=str(tmp_path / "garbage.pt"))
    # without the DataParallel prefix
    plain = {k.removeprefix("module."): v for k, v in state.items()}
    make_encoder("r3m", weights=_save(tmp_path / "plain.pt", plain, config))


# --- missing weights -------------------------------------------------------------------------------


@pytest.fixture
def offline(monkeypatch):
    import huggingface_hub.constants

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setattr(huggingface_hub.constants, "HF_HUB_OFFLINE", True)


@pytest.mark.parametrize(("name", "cls_name"), [("dinov2", "Dinov2Model"), ("clip", "CLIPVisionModelWithProjection")])
@pytest.mark.parametrize("allow_download", [False, True])
def test_hf_weights_missing_offline(offline, tmp_path, name, cls_name, allow_download):
    for weights in (str(tmp_path / "nothere"), "nonexistent-org/nonexistent-model"):
        with pytest.raises(WeightsNotFoundError) as e:
            make_encoder(name, weights=weights, allow_download=allow_download)
        msg = str(e.value)
        assert isinstance(e.value, FileNotFoundError)
        assert msg.startswith(f"{name}:") and repr(weights) in msg
        assert f"{cls_name}.from_pretrained" in msg or "M.from_pretrained" in msg
        assert "save_pretrained" in msg and "encode.weights" in msg and "hf download" in msg


def test_hf_default_weights_missing_offline(offline):
    from huggingface_hub import try_to_load_from_cache

    if isinstance(try_to_load_from_cache("facebook/dinov2-base", "config.json"), str):
        pytest.skip("facebook/dinov2-base is in the local Hugging Face cache")
    with pytest.raises(WeightsNotFoundError, match="'facebook/dinov2-base'"):
        make_encoder("dinov2")


def test_hf_folder_of_wrong_kind(offline, tmp_path, clip_dir):
    (tmp_path / "empty").mkdir()
    with pytest.raises(WeightsNotFoundError, match="exists but is not a saved Dinov2Model"):
        make_encoder("dinov2", weights=str(tmp_path / "empty"))
    with pytest.raises(ValueError, match="do not fit Dinov2Model"):  # no silent random initialisation
        make_encoder("dinov2", weights=str(clip_dir))


def test_r3m_weights_missing(tmp_path):
    with pytest.raises(WeightsNotFoundError, match=r"weights=None") as e:
        make_encoder("r3m")
    assert "r3m_50/model.pt" in str(e.value) and "encode.weights" in str(e.value)
    with pytest.raises(WeightsNotFoundError, match="not found") as e:
        make_encoder("r3m", weights=str(tmp_path / "model.pt"))
    assert "gdown" in str(e.value)


def test_the_dinov2_rejection_kernel_runs_on_the_replanners_plans_with_tiny_weights(dinov2_dir):
    # evaluate.reject_kernel: dinov2 builds DinoKernel(make_encoder("dinov2", weights=...)) and calls reject on
    # the candidates as the replanner holds them: float (n, 8, 3, r, r) in [-1, 1] at the diffusion resolution
    import torch

    from ise.planning.rejection import DinoKernel, reject

    kernel = DinoKernel(make_encoder("dinov2", weights=str(dinov2_dir)))
    g = torch.Generator().manual_seed(0)
    failed = torch.rand(8, 3, 32, 32, generator=g) * 2 - 1
    other = -failed  # a very different plan
    cand = torch.stack([failed, other]).numpy()
    d = kernel(cand, failed[None].numpy())
    assert d.shape == (2, 1) and d[0, 0] == pytest.approx(0.0, abs=1e-5) and d[1, 0] > 1e-4  # (a tiny random ViT)
    pick, score = reject(cand, [failed.numpy()], kernel)
    assert pick == 1 and score[1] > score[0]
    with pytest.raises(ValueError, match=r"\(n, T, 3, h, w\)"):
        kernel(np.zeros((2, 8, 32, 32), np.float32), failed[None].numpy())
