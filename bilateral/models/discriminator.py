"""The motion discriminator of stage one (as Body2Hands): real or generated hand motion."""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["MotionDiscriminator"]


class MotionDiscriminator(nn.Module):
    """Temporal convolutions over hands and their frame-to-frame change → one logit per window.

    The frame differences are an input of their own so that jitter, not only implausible poses,
    is visible to it.
    """

    def __init__(self, hand_dim: int = 90, channels: int = 64) -> None:
        super().__init__()
        self.layers = nn.Sequential(
            nn.Conv1d(2 * hand_dim, channels, kernel_size=4, stride=2, padding=1),
            nn.LeakyReLU(0.2),
            nn.Conv1d(channels, 2 * channels, kernel_size=4, stride=2, padding=1),
            nn.LeakyReLU(0.2),
            nn.Conv1d(2 * channels, 2 * channels, kernel_size=4, stride=2, padding=1),
            nn.LeakyReLU(0.2),
        )
        self.logit = nn.Linear(2 * channels, 1)

    def forward(self, hands: torch.Tensor) -> torch.Tensor:
        """Return logits ``(batch,)`` of standardised hand windows ``(batch, frames, hand_dim)``."""
        change = torch.diff(hands, dim=1, prepend=hands[:, :1])
        features = self.layers(torch.cat((hands, change), dim=-1).transpose(1, 2))
        return self.logit(features.mean(-1))[:, 0]
