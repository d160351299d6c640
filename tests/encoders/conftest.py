"""Tiny randomly initialised encoders saved in the formats `make_encoder` loads (no network, no real weights)."""

from __future__ import annotations

import numpy as np
import pytest

TINY_VIT = dict(hidden_size=32, intermediate_size=64, num_hidden_layers=1, num_attention_heads=2, image_size=224)


@pytest.fixture(scope="session")
def tiny_vit():
    """Config kwargs shared by the tiny ViTs (DINOv2, CLIP)."""
    return dict(TINY_VIT)


@pytest.fixture(scope="session")
def dinov2_dir(tmp_path_factory):
    """A `save_pretrained` folder of a 1-layer, 32-wide `Dinov2Model` (patch 14)."""
    import torch
    from transformers import Dinov2Config, Dinov2Model

    torch.manual_seed(0)
    path = tmp_path_factory.mktemp("dinov2")
    Dinov2Model(Dinov2Config(patch_size=14, **TINY_VIT)).save_pretrained(path)
    return path


@pytest.fixture(scope="session")
def clip_dir(tmp_path_factory):
    """A `save_pretrained` folder of a tiny `CLIPVisionModelWithProjection` (projection_dim 16)."""
    import torch
    from transformers import CLIPVisionConfig, CLIPVisionModelWithProjection

    torch.manual_seed(1)
    path = tmp_path_factory.mktemp("clip")
    CLIPVisionModelWithProjection(CLIPVisionConfig(patch_size=32, projection_dim=16, **TINY_VIT)).save_pretrained(path)
    return path


@pytest.fixture(scope="session")
def r3m_ckpt(tmp_path_factory):
    """A tiny ResNet (layers (1,1,1,1), width 8) saved in R3M's checkpoint format, with random BN statistics."""
    import torch

    from ise.encoders.resnet import ResNet

    torch.manual_seed(2)
    net = ResNet(layers=(1, 1, 1, 1), width=8)
    for m in net.modules():
        if isinstance(m, torch.nn.BatchNorm2d):
            m.running_mean.uniform_(-0.1, 0.1)
            m.running_var.uniform_(0.5, 1.5)
            m.weight.data.uniform_(0.5, 1.5)
    state = {f"module.convnet.{k}": v for k, v in net.state_dict().items()}
    state["module.lang_enc.proj.weight"] = torch.zeros(4, 4)  # R3M's language head: ignored
    state["module.lang_rew.pred.0.weight"] = torch.zeros(4, 4)
    path = tmp_path_factory.mktemp("r3m") / "model.pt"
    torch.save({"r3m": state, "config": {"layers": [1, 1, 1, 1], "width": 8}}, path)
    return path


@pytest.fixture(scope="session")
def videos():
    """Three random uint8 videos (3, 8, 64, 64, 3)."""
    rng = np.random.default_rng(0)
    return rng.integers(0, 256, size=(3, 8, 64, 64, 3), dtype=np.uint8)
