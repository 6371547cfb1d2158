"""Hand projection (BOTH2Hands eq. 8) between normalised feature spaces.

The text branch works on normalised local hands and the blender on normalised global hands; the
projection itself is geometry in physical units. This module converts, projects and converts back.
"""

from __future__ import annotations

import torch

from both2hands.geometry import NormalizationStats, Skeleton, project_hands

__all__ = ["blender_text_input", "project_normalized"]


def project_normalized(
    hands_local: torch.Tensor,
    body: torch.Tensor,
    stats: dict[str, NormalizationStats],
    skeleton: Skeleton,
) -> torch.Tensor:
    """Return normalised global hands ``X_T`` ``(batch, frames, 30, 9)`` of normalised local hands.

    Args:
        hands_local: normalised ``x_T`` ``(batch, frames, 30, 9)``.
        body: normalised ``C_B`` ``(batch, frames, 22, 9)``.
        stats: normalisation statistics with keys ``"body"``, ``"hands_global"``, ``"hands_local"``.
        skeleton: the skeleton the features were computed on.
    """
    local = stats["hands_local"].denormalize(hands_local).double()
    body_global = stats["body"].denormalize(body).double()
    projected = project_hands(body_global, local, skeleton)
    return stats["hands_global"].normalize(projected.to(hands_local.dtype))


def blender_text_input(
    hands_local: torch.Tensor, projected: torch.Tensor, hand_projection: bool
) -> torch.Tensor:
    """Return the text-branch hands the blender reads: ``X_T`` (``projected``, eq. 8) or, for the
    "w/o hand projection" ablation (``ModelConfig.hand_projection`` False), ``x_T`` itself."""
    return projected if hand_projection else hands_local
