"""Small building blocks shared by the bilateral networks."""

from __future__ import annotations

from itertools import pairwise

from torch import nn

__all__ = ["mlp"]


def mlp(*widths: int) -> nn.Sequential:
    """Return ``Linear(widths[0], widths[1]) → GELU → … → Linear(widths[-2], widths[-1])``."""
    if len(widths) < 2:
        raise ValueError(f"an MLP needs an input and an output width, got {widths}.")
    layers: list[nn.Module] = []
    for index, (width_in, width_out) in enumerate(pairwise(widths)):
        if index:
            layers.append(nn.GELU())
        layers.append(nn.Linear(width_in, width_out))
    return nn.Sequential(*layers)
