"""Fixtures of the training tests."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from both2hands.config import config_from_dict, merge_config_dicts, read_config_mapping
from both2hands.models import DenoiserConfig, HandDenoiser
from both2hands.training import TrainConfig
from both2hands.training.config import upgrade_recipe

CONFIGS = Path(__file__).resolve().parents[2] / "configs" / "both2hands"
_SIZES = {"latent_dim": 32, "num_layers": 1, "num_heads": 2, "ff_dim": 32}
_TINY = {
    "model": {
        "body_denoiser": _SIZES,
        "text_denoiser": {**_SIZES, "text_dim": 16, "text_tokens": 12},
        "blender": _SIZES,
        "text_encoder": {"name": "tiny-clip"},
        "window": 30,
    },
    "data": {"stride": 15, "balance_gestures": 0.0},  # the demo clips have no gesture labels
    "optim": {"batch_size": 4, "warmup_steps": 2},
    "stage1": {"steps": 3},
    "stage2": {"steps": 3, "windows": 3, "sampler": "ddim"},
    "log_every": 1,
    "checkpoint_every": 2,
}


@pytest.fixture
def reader_denoiser() -> Callable[..., HandDenoiser]:
    """Return a maker of small seeded text denoisers with the per-hand reader (16-d text, 12
    tokens, a token per hand per two frames, one reader layer, width 32):
    ``reader_denoiser(**config)`` sets further ``DenoiserConfig`` fields."""

    def make(**config) -> HandDenoiser:
        torch.manual_seed(0)
        base = {
            "text_dim": 16,
            "text_tokens": 12,
            "hand_tokens": True,
            "frames_per_token": 2,
            "hand_text_layers": 1,
            "latent_dim": 32,
            "num_layers": 1,
            "num_heads": 2,
            "ff_dim": 64,
            "dropout": 0.0,
        }
        return HandDenoiser(DenoiserConfig(**{**base, **config}))

    return make


@pytest.fixture(scope="session")
def tiny_recipe() -> Callable[..., TrainConfig]:
    """Return a maker of shipped recipes at a tiny size (width 32, one layer, the tiny CLIP stub,
    30-frame windows, three stage-1 and three stage-2 steps): ``tiny_recipe(recipe, output,
    **overrides)`` reads ``configs/both2hands/<recipe>`` and trains into ``output``; the
    overrides replace ``TrainConfig`` fields."""

    def make(recipe: str, output: Path, **overrides) -> TrainConfig:
        data, _ = read_config_mapping(TrainConfig, CONFIGS / recipe, upgrade_recipe)
        data = merge_config_dicts(TrainConfig, data, {**_TINY, "output_dir": str(output)})
        return replace(config_from_dict(TrainConfig, data), **overrides)

    return make
