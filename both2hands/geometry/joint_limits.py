"""Anatomical limits of the hand joints: no generated joint turns further than the data does.

A limit is the largest rotation angle (the axis-angle's length, in degrees) that each of the 30
hand joints (SMPL-H joints 22–51: left hand, then right) reaches in a model's training data, plus
a margin. ``limit_hand_pose`` shortens any longer axis-angle to its joint's limit, keeping the
axis: a continuous map that leaves every pose within the limits as it is.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import torch

__all__ = ["JOINT_LIMIT_MARGIN", "check_joint_limits", "joint_limits_of", "limit_hand_pose"]

JOINT_LIMIT_MARGIN = 10.0
"""Degrees added to the data's largest angle of each joint."""

_HAND_JOINTS = 30


def joint_limits_of(
    hand_poses: Sequence[np.ndarray], margin: float = JOINT_LIMIT_MARGIN
) -> tuple[float, ...]:
    """Return the limit of each hand joint: the largest angle (degrees) over ``hand_poses``
    (arrays ``(frames, 30, 3)``, axis-angle) plus ``margin``, at most 180."""
    largest = np.zeros(_HAND_JOINTS)
    for pose in hand_poses:
        if len(pose):
            largest = np.maximum(largest, np.linalg.norm(pose, axis=-1).max(axis=0))
    return tuple(round(min(180.0, math.degrees(angle) + margin), 3) for angle in largest)


def check_joint_limits(limits: Sequence[float] | None) -> None:
    """Raise ``ValueError`` unless ``limits`` is None or 30 finite angles in (0, 180] degrees."""
    if limits is None:
        return
    if len(limits) != _HAND_JOINTS:
        raise ValueError(f"joint_limits must hold {_HAND_JOINTS} angles, got {len(limits)}.")
    for joint, limit in enumerate(limits):
        if not isinstance(limit, (int, float)) or not 0.0 < limit <= 180.0:
            raise ValueError(
                f"joint_limits[{joint}] must be an angle in (0, 180] degrees, got {limit!r}."
            )


def limit_hand_pose(hand_pose: torch.Tensor, limits: Sequence[float] | None) -> torch.Tensor:
    """Return ``hand_pose`` ``(..., 30, 3)`` (axis-angle) with each joint's angle at most its
    limit (degrees), the axis kept; ``limits`` None returns it as it is."""
    if limits is None:
        return hand_pose
    bound = torch.tensor([math.radians(limit) for limit in limits], dtype=hand_pose.dtype)
    angle = torch.linalg.vector_norm(hand_pose, dim=-1, keepdim=True)
    scale = torch.where(
        angle > bound[:, None], bound[:, None] / angle.clamp_min(1e-12), torch.ones_like(angle)
    )
    return hand_pose * scale
