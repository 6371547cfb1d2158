"""Motion features of BOTH2Hands (paper §4.1–4.2) and the hand projection (eq. 8).

Per joint, a feature is 3 position + 6 rotation (6D, first two rows) = 9 values:

- global body ``C_B``: ``(..., 22, 9)`` world positions and global rotations of joints 0–21;
- global hands ``X_B``: ``(..., 30, 9)`` the same for joints 22–51;
- local hands ``x_T``: ``(..., 30, 9)`` rotations relative to the parent joint, positions relative
  to each hand's wrist in the wrist's own frame (FK with the body rotations zeroed, minus the wrist
  position; eqs. 6–7).

Projection (eq. 8): ``X_T = FK(cat(IK(C_B), x_T))``, with the root translation read from ``C_B``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from both2hands.geometry.kinematics import forward_kinematics, inverse_kinematics
from both2hands.geometry.rotations import matrix_to_axis_angle, matrix_to_rot6d, rot6d_to_matrix
from both2hands.geometry.skeleton import (
    BODY_JOINTS,
    HAND_JOINTS,
    LEFT_HAND_JOINTS,
    LEFT_WRIST,
    NUM_BODY_JOINTS,
    NUM_HAND_JOINTS,
    PARENTS,
    RIGHT_HAND_JOINTS,
    RIGHT_WRIST,
    Skeleton,
)

__all__ = [
    "FEATURE_DIM",
    "MotionFeatures",
    "global_features",
    "hand_pose_from_global",
    "local_hand_features",
    "motion_features",
    "project_hands",
]

_HAND_PARENTS_FROM_LEFT_WRIST = [
    PARENTS[j] - LEFT_WRIST for j in range(HAND_JOINTS.start, HAND_JOINTS.stop)
]

FEATURE_DIM = 9


@dataclass(frozen=True)
class MotionFeatures:
    """The three feature streams of one motion (shapes with a leading ``(...)``, usually frames)."""

    body_global: torch.Tensor
    """``C_B``: ``(..., 22, 9)``."""
    hands_global: torch.Tensor
    """``X_B``: ``(..., 30, 9)``."""
    hands_local: torch.Tensor
    """``x_T``: ``(..., 30, 9)``."""


def _pack(positions: torch.Tensor, rotations: torch.Tensor) -> torch.Tensor:
    return torch.cat((positions, matrix_to_rot6d(rotations)), dim=-1)


def global_features(
    local_rotations: torch.Tensor,
    skeleton: Skeleton,
    root_translation: torch.Tensor | None = None,
) -> torch.Tensor:
    """Return global features ``(..., 52, 9)`` (position, 6D global rotation) of every joint.

    ``local_rotations`` is ``(..., 52, 3, 3)``; ``root_translation`` ``(..., 3)``.
    """
    rotations, positions = forward_kinematics(
        local_rotations, skeleton.offsets, skeleton.parents, root_translation
    )
    return _pack(positions, rotations)


def local_hand_features(local_rotations: torch.Tensor, skeleton: Skeleton) -> torch.Tensor:
    """Return the local hand features ``x_T`` ``(..., 30, 9)`` (paper eqs. 6–7).

    Rotations are the hand joints' own local rotations; positions come from FK with every body
    rotation set to the identity and no translation, minus the wrist of the same hand, so they
    depend on the finger pose only.
    """
    hands_only = local_rotations.clone()
    hands_only[..., BODY_JOINTS, :, :] = torch.eye(
        3, dtype=local_rotations.dtype, device=local_rotations.device
    )
    _, positions = forward_kinematics(hands_only, skeleton.offsets, skeleton.parents)
    left = positions[..., LEFT_HAND_JOINTS, :] - positions[..., LEFT_WRIST : LEFT_WRIST + 1, :]
    right = positions[..., RIGHT_HAND_JOINTS, :] - positions[..., RIGHT_WRIST : RIGHT_WRIST + 1, :]
    return _pack(torch.cat((left, right), dim=-2), local_rotations[..., HAND_JOINTS, :, :])


def motion_features(
    local_rotations: torch.Tensor,
    skeleton: Skeleton,
    root_translation: torch.Tensor | None = None,
) -> MotionFeatures:
    """Return ``C_B``, ``X_B`` and ``x_T`` for local rotations ``(..., 52, 3, 3)``."""
    full = global_features(local_rotations, skeleton, root_translation)
    return MotionFeatures(
        body_global=full[..., BODY_JOINTS, :],
        hands_global=full[..., HAND_JOINTS, :],
        hands_local=local_hand_features(local_rotations, skeleton),
    )


def project_hands(
    body_global: torch.Tensor, hands_local: torch.Tensor, skeleton: Skeleton
) -> torch.Tensor:
    """Return ``X_T = FK(cat(IK(C_B), x_T))`` ``(..., 30, 9)``: local hands placed on a body.

    Args:
        body_global: ``C_B`` ``(..., 22, 9)``; its global rotations give the body's local
            rotations through IK and its root position gives the root translation.
        hands_local: ``x_T`` ``(..., 30, 9)``; only its local rotations are used (the positions
            follow from FK on the skeleton).
        skeleton: the skeleton whose offsets define the bone lengths.

    The official code drops the root translation here; this implementation keeps it, so that the
    projected hands sit on the wrists of ``C_B`` wherever the body is.
    """
    if body_global.shape[-2:] != (NUM_BODY_JOINTS, FEATURE_DIM):
        raise ValueError(
            f"body_global must have shape (..., 22, 9), got {tuple(body_global.shape)}."
        )
    if hands_local.shape[-2:] != (NUM_HAND_JOINTS, FEATURE_DIM):
        raise ValueError(
            f"hands_local must have shape (..., 30, 9), got {tuple(hands_local.shape)}."
        )
    body_rotations = rot6d_to_matrix(body_global[..., 3:])
    body_local = inverse_kinematics(body_rotations, PARENTS[:NUM_BODY_JOINTS])
    hand_local = rot6d_to_matrix(hands_local[..., 3:])
    # numpy's, not torch.broadcast_shapes: that one imports torch's symbolic shapes (seconds).
    batch_shape = np.broadcast_shapes(body_local.shape[:-3], hand_local.shape[:-3])
    local_rotations = torch.cat(
        (body_local.expand(*batch_shape, -1, 3, 3), hand_local.expand(*batch_shape, -1, 3, 3)),
        dim=-3,
    )
    offsets = skeleton.offsets.to(body_global)
    root_translation = body_global[..., 0, :3] - offsets[0]
    full = global_features(local_rotations, skeleton, root_translation.expand(*batch_shape, 3))
    return full[..., HAND_JOINTS, :]


def hand_pose_from_global(hands_global: torch.Tensor, body_global: torch.Tensor) -> torch.Tensor:
    """Return the local hand axis-angle ``(samples, frames, 30, 3)`` (float64) of global hands.

    Args:
        hands_global: ``X`` ``(samples, frames, 30, 9)``; only the global rotations are used (FK of
            the result recomputes the positions).
        body_global: the physical ``C_B`` ``(frames, 22, 9)`` whose wrists the hand rotations are
            made relative to.

    The one conversion from generated global hands to SMPL-H joints 22–51 (left 15, right 15).
    """
    samples = hands_global.shape[0]
    # Every hand joint's parent is a wrist or a hand joint: only the wrists' body rotations are
    # needed (``local[j] = global[parent(j)]^T @ global[j]``, as ``inverse_kinematics``).
    wrists = body_global[:, LEFT_WRIST : RIGHT_WRIST + 1, 3:].double()
    wrists = rot6d_to_matrix(wrists).expand(samples, -1, -1, -1, -1)
    hand_rotations = rot6d_to_matrix(hands_global[..., 3:].double())
    known = torch.cat((wrists, hand_rotations), dim=-3)  # joints 20..51
    parents = known[..., _HAND_PARENTS_FROM_LEFT_WRIST, :, :]
    return matrix_to_axis_angle(parents.transpose(-1, -2) @ hand_rotations)
