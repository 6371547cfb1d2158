"""The bilateral model's data: 8 upper-body joints in, 30 hand joints out, 64-frame windows.

Paper §3.1: each frame's body ``b^t ∈ R^24`` is 8 SMPL-H joints (collars 13/14, shoulders 16/17,
elbows 18/19, wrists 20/21) as axis-angle, and the hands ``h^t ∈ R^90`` are the 30 finger
joints (left 15, then right 15) as axis-angle. Any ``Motion`` source works (synthetic folders,
BOTH57M, AMASS); clips at another frame rate are resampled to the model's first.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
from einops import rearrange

from both2hands.geometry import NormalizationStats
from both2hands.motion import Motion, resample
from both2hands.motion.windows import window_starts

__all__ = [
    "BODY_DIM",
    "HAND_DIM",
    "SINGLE_HAND_DIM",
    "UPPER_BODY_JOINTS",
    "BilateralStats",
    "WindowBank",
    "split_hands",
    "upper_body",
]

UPPER_BODY_JOINTS = (13, 14, 16, 17, 18, 19, 20, 21)
"""SMPL-H joints of ``b^t``: left/right collar, shoulder, elbow, wrist."""
BODY_DIM = 3 * len(UPPER_BODY_JOINTS)  # 24
HAND_DIM = 90
SINGLE_HAND_DIM = 45


def upper_body(motion: Motion) -> np.ndarray:
    """Return the 8 upper-body joints' axis-angle ``(frames, 24)`` of a motion."""
    indices = [joint - 1 for joint in UPPER_BODY_JOINTS]  # body_pose holds joints 1–21
    return motion.body_pose[:, indices].reshape(motion.num_frames, BODY_DIM)


def split_hands(hands: torch.Tensor) -> torch.Tensor:
    """Return ``(..., 2, 45)`` (left, right) of two-hand vectors ``(..., 90)``."""
    return rearrange(hands, "... (hand values) -> ... hand values", hand=2)


@dataclass(frozen=True)
class BilateralStats:
    """Per-dimension standardisation of the body ``(24,)`` and the hands ``(90,)``."""

    body: NormalizationStats
    hands: NormalizationStats

    @classmethod
    def fit(cls, body: torch.Tensor, hands: torch.Tensor) -> BilateralStats:
        """Return statistics of frames ``(frames, 24)`` and ``(frames, 90)``."""
        return cls(
            NormalizationStats.fit(body, feature_dims=1),
            NormalizationStats.fit(hands, feature_dims=1),
        )


def _at_rate(motion: Motion, fps: float) -> Motion:
    return motion if abs(motion.fps - fps) < 1e-9 else resample(motion, fps)


class WindowBank:
    """All training frames in two float32 tables and the start of every 64-frame window.

    Clips shorter than ``window`` are dropped (B2H and TED Hands hold only full 64-frame
    sequences). Frames are kept once; a window is a slice, so memory is the frames' size.
    """

    def __init__(
        self, motions: Sequence[Motion], window: int = 64, stride: int = 32, fps: float = 30.0
    ) -> None:
        bodies, hands, starts, offset = [], [], [], 0
        for motion in motions:
            motion = _at_rate(motion, fps)
            if motion.num_frames < window:
                continue
            bodies.append(upper_body(motion))
            hands.append(motion.hand_pose.reshape(motion.num_frames, HAND_DIM))
            starts += [offset + s for s in window_starts(motion.num_frames, window, stride)]
            offset += motion.num_frames
        if not starts:
            raise ValueError(f"No clip has at least {window} frames; cannot cut training windows.")
        self.window = window
        self.body = torch.from_numpy(np.concatenate(bodies)).float()
        self.hands = torch.from_numpy(np.concatenate(hands)).float()
        self.starts = torch.tensor(starts, dtype=torch.long)

    def __len__(self) -> int:
        return len(self.starts)

    @property
    def num_frames(self) -> int:
        """Return the number of stored frames."""
        return self.body.shape[0]

    def windows(self, indices: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Return body ``(batch, window, 24)`` and hands ``(batch, window, 90)`` of windows."""
        frames = self.starts[indices][:, None] + torch.arange(self.window)
        return self.body[frames], self.hands[frames]
