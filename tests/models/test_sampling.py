"""Evaluation's model loading without Lightning (ise.models.sampling): checkpoints written by a real
Lightning fit load into the same networks with the same weights and give the same plans; a wrong or
corrupt file is named with its fix; loading a planner imports no Lightning."""

from __future__ import annotations

import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import lightning as L
import pytest
import torch

from ise.constants import CKPT_FILE
from ise.models import MODE_PLAN
from ise.models.checkpoint import CheckpointError, load_module
from ise.models.module import UpsamplerModule, VideoDiffusionModule
from ise.models.sampling import load_upsampler, load_video_model
from ise.models.unet import UNetConfig

ROOT = Path(__file__).resolve().parents[2]
TINY = UNetConfig(base_channels=8, channel_mult=(1, 2), num_res_blocks=1, attention_levels=(1,), state_dim=4,
                  cond_dim=16, n_tasks=5)
R = 8  # diffusion resolution of the tiny model


class _Clips(torch.utils.data.Dataset):
    def __len__(self):
        return 4

    def __getitem__(self, i):
        g = torch.Generator().manual_seed(i)
        return {"video": torch.rand(8, 3, R, R, generator=g) * 2 - 1, "success": torch.tensor(i % 2 == 0),
                "has_state": torch.tensor(True), "state": torch.randn(4, generator=g), "task": torch.tensor(i % 5)}


class _Pairs(torch.utils.data.Dataset):
    def __len__(self):
        return 2

    def __getitem__(self, i):
        g = torch.Generator().manual_seed(i)
        return torch.rand(8, 3, R, R, generator=g) * 2 - 1, torch.rand(8, 3, 4 * R, 4 * R, generator=g) * 2 - 1


def _fit(module, data, path: Path, steps: int) -> None:
    trainer = L.Trainer(max_steps=steps, accelerator="cpu", logger=False, enable_checkpointing=False,
                        enable_progress_bar=False, enable_model_summary=False)
    trainer.fit(module, torch.utils.data.DataLoader(data, batch_size=2))
    path.parent.mkdir(parents=True, exist_ok=True)
    trainer.save_checkpoint(path)


@pytest.fixture(scope="module")
def models(tmp_path_factory) -> Path:
    """A models directory as the train stage writes it: video/last.ckpt (3 steps) and upsampler/last.ckpt."""
    root = tmp_path_factory.mktemp("models")
    torch.manual_seed(0)
    video = VideoDiffusionModule(asdict(TINY), sampling_steps=3, guidance_scale=1.5,
                                 data={"state": "pca", "encoder": "pixels", "resolution": R})
    _fit(video, _Clips(), root / "video" / CKPT_FILE, 3)
    _fit(UpsamplerModule(base_channels=4), _Pairs(), root / "upsampler" / CKPT_FILE, 1)
    return root


def test_the_video_model_loads_the_lightning_modules_ema_and_plans_the_same(models):
    path = models / "video" / CKPT_FILE
    lit = load_module(VideoDiffusionModule, path).eval()
    plain = load_video_model(path)
    ours, theirs = plain.ema.state_dict(), lit.ema.state_dict()
    assert ours.keys() == theirs.keys()
    assert all(torch.equal(ours[k], theirs[k]) for k in ours)
    trained = lit.net.state_dict()
    assert any(not torch.equal(theirs[k], trained[k]) for k in theirs)  # the EMA's weights, not the trained net's
    assert plain.hparams.data == lit.hparams.data and plain.hparams["guidance_scale"] == 1.5
    assert not plain.ema.training and not any(p.requires_grad for p in plain.ema.parameters())
    g = torch.Generator().manual_seed(1)
    first, task, state = torch.rand(2, 3, R, R, generator=g) * 2 - 1, torch.tensor([0, 3]), torch.randn(2, 4, generator=g)
    noise = torch.randn(2, 7, 3, R, R, generator=g)
    kw = {"solver": "dpmpp", "spacing": "trailing", "steps": 2, "noise": noise}
    a = plain.sample(first, task, state, None, MODE_PLAN, **kw)
    b = lit.sample(first, task, state, None, MODE_PLAN, **kw)
    assert torch.equal(a, b)
    # guided (the trained 1.5) and unguided plans differ: the loaded guidance scale is in use
    assert not torch.equal(a, plain.sample(first, task, state, None, MODE_PLAN, guidance_scale=0.0, **kw))
    with pytest.raises(AttributeError, match="EMA network only"):
        plain.net


def test_the_upsampler_loads_the_lightning_modules_network(models):
    path = models / "upsampler" / CKPT_FILE
    lit = load_module(UpsamplerModule, path).net.eval()
    plain = load_upsampler(path)
    low = torch.rand(1, 8, 3, R, R) * 2 - 1
    with torch.no_grad():
        assert torch.equal(plain(low), lit(low))


def test_a_wrong_missing_or_corrupt_checkpoint_is_named_with_its_fix(models, tmp_path):
    with pytest.raises(CheckpointError, match="does not hold a trained video model.*dvc checkout"):
        load_video_model(models / "upsampler" / CKPT_FILE)
    with pytest.raises(CheckpointError, match="missing: run `dvc repro train`"):
        load_video_model(tmp_path / "video" / CKPT_FILE)
    bad = tmp_path / "video" / CKPT_FILE
    bad.parent.mkdir()
    bad.write_bytes((models / "video" / CKPT_FILE).read_bytes()[:1000])
    with pytest.raises(CheckpointError, match="unreadable"):
        load_video_model(bad)


def test_loading_a_planner_imports_no_lightning(models):
    code = ("import sys\nfrom pathlib import Path\nimport ise.eval.run, ise.eval.conditioning\n"
            "from ise.planning.planner import load_planner\n"
            f"p = load_planner(Path({str(models)!r}))\n"
            "assert p.upsampler is not None and p.resolution == 8\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('lightning', 'pytorch_lightning', "
            "'torchmetrics')))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "[]", out.stdout
