"""Fixtures of the training tests."""

from __future__ import annotations

from collections.abc import Callable

import pytest
import torch

from both2hands.models import DenoiserConfig, HandDenoiser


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
