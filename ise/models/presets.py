"""Model-size presets of the `train` params section (null fields take the preset's value)."""

from __future__ import annotations

PRESETS = {
    # factorised (2+1)-D convolutions, base 24, batch 8: a training step costs ~0.18x the 3-D base-32
    # batch-16 one it replaced (reports/bench/model.json), so the pipeline fits on a CPU without AMX
    "default": {"network": "unet3d", "conv": "2+1d", "base_channels": 24, "channel_mult": [1, 2, 2],
                "num_res_blocks": 1, "attention_levels": [2], "batch_size": 8, "max_steps": 1600, "lr": 2e-4},
    "paper": {"network": "unet3d", "conv": "3d", "base_channels": 128, "channel_mult": [1, 2, 3, 4],
              "num_res_blocks": 2, "attention_levels": [1, 2, 3], "batch_size": 128, "max_steps": 12_000, "lr": 1e-4},
}


def resolve_train_params(p):
    """TrainParams with every null size field filled from ``p.preset``."""
    preset = PRESETS[p.preset]
    return p.model_copy(update={k: v for k, v in preset.items() if getattr(p, k) is None})
