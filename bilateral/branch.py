"""``BilateralBodyBranch``: the bilateral model as a ``both2hands`` body branch (a plug-in).

Registered as ``bilateral`` in the entry-point group ``both2hands.body_branches``, so
``both2hands.branches.load_body_branch("bilateral")`` finds it without both2hands importing us.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from bilateral.checkpoint import load_bilateral_model
from bilateral.model import BilateralModel
from both2hands.motion import Motion

__all__ = ["BilateralBodyBranch"]


class BilateralBodyBranch:
    """Hands from the upper body by the bilateral model (stage one, then PSS when enabled)."""

    name = "bilateral"

    def __init__(self, model: BilateralModel) -> None:
        self.model = model
        self.fps = model.config.fps

    @classmethod
    def from_pretrained(cls, checkpoint: str | Path | None = None) -> BilateralBodyBranch:
        """Return the branch of a model folder (None: the model shipped with the package)."""
        return cls(load_bilateral_model(checkpoint))

    def hand_poses(
        self, motions: Sequence[Motion], *, num_samples: int = 1, seed: int = 0
    ) -> list[np.ndarray]:
        """For each motion, ``(num_samples, frames, 30, 3)`` axis-angle hands at its own frames.

        Motion ``i`` is sampled with seed ``seed + i``, so a result does not depend on which
        other motions share the call.
        """
        return [
            self.model.hand_poses(motion, num_samples=num_samples, seed=seed + index)
            for index, motion in enumerate(motions)
        ]
