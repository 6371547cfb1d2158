"""Fixtures of the model tests."""

from __future__ import annotations

from collections.abc import Callable

import pytest
import torch

from both2hands.models import DenoiserConfig, HandDenoiser


@pytest.fixture
def small_denoiser() -> Callable[..., HandDenoiser]:
    """Return a maker of small seeded eval-mode denoisers: ``small_denoiser(**config)`` sets
    ``DenoiserConfig`` fields over width 32, 2 layers, 2 heads and feed-forward 64."""

    def make(**config) -> HandDenoiser:
        torch.manual_seed(0)
        sizes = {"latent_dim": 32, "num_layers": 2, "num_heads": 2, "ff_dim": 64}
        return HandDenoiser(DenoiserConfig(**{**sizes, **config})).eval()

    return make
