"""The MLP autoencoders of stage one: the single-hand autoencoder (BHD) and the perceptual one."""

from __future__ import annotations

import torch
from torch import nn

from bilateral.models.layers import mlp

__all__ = ["MLPAutoencoder"]


class MLPAutoencoder(nn.Module):
    """A per-frame MLP autoencoder ``(..., input_dim) → (..., latent_dim) → (..., input_dim)``.

    As the single-hand autoencoder (``input_dim = 45``) its encoder ``E`` and decoder ``D`` give
    the targets of ``L_dis`` (eq. 1); as the two-hand perceptual network ``φ`` (``input_dim =
    90``) its encoder gives the features of ``L_perc`` and of the PSS prototypes.
    """

    def __init__(self, input_dim: int, hidden_dim: int, latent_dim: int) -> None:
        super().__init__()
        self.encoder = mlp(input_dim, hidden_dim, hidden_dim, latent_dim)
        self.decoder = mlp(latent_dim, hidden_dim, hidden_dim, input_dim)

    def encode(self, values: torch.Tensor) -> torch.Tensor:
        """Return latents ``(..., latent_dim)`` of inputs ``(..., input_dim)``."""
        return self.encoder(values)

    def decode(self, latent: torch.Tensor) -> torch.Tensor:
        """Return reconstructions ``(..., input_dim)`` of latents ``(..., latent_dim)``."""
        return self.decoder(latent)

    def forward(self, values: torch.Tensor) -> torch.Tensor:
        """Return the reconstruction ``D(E(values))``."""
        return self.decode(self.encode(values))
