"""Forward and inverse kinematics on a kinematic tree, vectorised level by level.

FK visits the tree one depth level at a time: all joints of a level are updated together against
their parents, so an SMPL-H skeleton (depth 10) costs 10 vectorised steps whatever the batch size,
instead of one Python step per joint.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import torch

__all__ = ["forward_kinematics", "inverse_kinematics", "tree_levels"]


@lru_cache(maxsize=32)
def tree_levels(parents: tuple[int, ...]) -> tuple[tuple[tuple[int, ...], tuple[int, ...]], ...]:
    """Return, for each depth below the root, the ``(joints, their parents)`` of that depth.

    ``parents[j]`` must be smaller than ``j`` (a topologically sorted tree) and ``parents[0] == -1``.
    """
    if not parents or parents[0] != -1:
        raise ValueError("parents[0] must be -1 (joint 0 is the root).")
    depth = [0] * len(parents)
    for joint, parent in enumerate(parents[1:], start=1):
        if not 0 <= parent < joint:
            raise ValueError(f"parents[{joint}] = {parent}: each parent must precede its child.")
        depth[joint] = depth[parent] + 1
    levels = []
    for level in range(1, max(depth) + 1):
        joints = tuple(j for j, d in enumerate(depth) if d == level)
        levels.append((joints, tuple(parents[j] for j in joints)))
    return tuple(levels)


@lru_cache(maxsize=32)
def _level_indices(parents: tuple[int, ...]) -> tuple[tuple[torch.Tensor, torch.Tensor], ...]:
    """Return ``tree_levels(parents)`` as index tensors ``(joints, their parents)`` per level."""
    return tuple(
        (torch.tensor(joints), torch.tensor(joint_parents))
        for joints, joint_parents in tree_levels(parents)
    )


def forward_kinematics(
    local_rotations: torch.Tensor,
    offsets: torch.Tensor,
    parents: Sequence[int],
    root_translation: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Return global rotations ``(..., J, 3, 3)`` and joint positions ``(..., J, 3)``.

    Args:
        local_rotations: ``(..., J, 3, 3)`` rotation of each joint relative to its parent (the
            root's is its global orientation).
        offsets: ``(J, 3)`` or ``(..., J, 3)`` rest offset of each joint from its parent;
            ``offsets[0]`` is the root's rest position.
        parents: ``J`` parent indices, ``-1`` for the root, each parent before its child.
        root_translation: optional ``(..., 3)`` translation added to every joint (AMASS ``trans``).

    The root is at ``offsets[0] + root_translation``; joint ``j`` is at
    ``position[parent] + global_rotation[parent] @ offsets[j]`` and has global rotation
    ``global_rotation[parent] @ local_rotations[j]``, as in ``smplx.lbs.batch_rigid_transform``.

    Internally the batch is moved to the last axis, ``(J, 3, 3, N)``, where the 3×3 products of a
    whole level are a few broadcast multiply-adds over long contiguous rows: several times faster
    on a CPU than batched ``matmul`` on millions of tiny matrices. Each level gathers its joints'
    rows and writes its results back in place, so the joints keep their own order throughout.
    """
    parents = tuple(int(p) for p in parents)
    num_joints = len(parents)
    if local_rotations.shape[-3:] != (num_joints, 3, 3):
        raise ValueError(
            f"local_rotations must have shape (..., {num_joints}, 3, 3), got {tuple(local_rotations.shape)}."
        )
    if offsets.shape[-2:] != (num_joints, 3):
        raise ValueError(
            f"offsets must have shape (..., {num_joints}, 3), got {tuple(offsets.shape)}."
        )
    if root_translation is not None and root_translation.shape[-1:] != (3,):
        raise ValueError(
            f"root_translation must have shape (..., 3), got {tuple(root_translation.shape)}."
        )
    batch_shape = local_rotations.shape[:-3]
    device = local_rotations.device

    # (..., J, 3, 3) -> (J, 3, 3, N): one transposing copy, rows contiguous over the batch.
    local = local_rotations.reshape(-1, num_joints * 9).t().contiguous()
    count = local.shape[-1]
    local = local.view(num_joints, 3, 3, count)
    offsets = offsets.to(local_rotations)
    if offsets.dim() == 2:
        bone = offsets[:, :, None]  # (J, 3, 1), broadcast over N
    else:
        bone = offsets.expand(*batch_shape, num_joints, 3).reshape(count, num_joints * 3)
        bone = bone.t().contiguous().view(num_joints, 3, count)

    rotations = torch.empty_like(local)
    positions = local.new_empty(num_joints, 3, count)
    rotations[0] = local[0]
    positions[0] = bone[0]
    if root_translation is not None:
        translation = root_translation.to(local_rotations).expand(*batch_shape, 3).reshape(-1, 3)
        positions[0] = positions[0] + translation.t()
    for joints, joint_parents in _level_indices(parents):
        joints, joint_parents = joints.to(device), joint_parents.to(device)
        parent_rotations = rotations.index_select(0, joint_parents)  # (k, 3, 3, N)
        child_rotations = local.index_select(0, joints)
        child_bones = bone.index_select(0, joints)
        # R_child[i, m] = sum_j R_parent[i, j] R_local[j, m];  p_child = p_parent + R_parent @ offset
        level_rotations = parent_rotations[:, :, 0, None, :] * child_rotations[:, None, 0, :, :]
        level_positions = positions.index_select(0, joint_parents)
        for j in (1, 2):
            level_rotations.addcmul_(
                parent_rotations[:, :, j, None, :], child_rotations[:, None, j, :, :]
            )
        for j in (0, 1, 2):
            level_positions.addcmul_(parent_rotations[:, :, j, :], child_bones[:, None, j, :])
        rotations.index_copy_(0, joints, level_rotations)
        positions.index_copy_(0, joints, level_positions)

    # (J, 3, 3, N) -> (N, J, 3, 3): the transposing copy back, batch first.
    global_rotations = rotations.view(num_joints * 9, count).t().contiguous()
    joint_positions = positions.view(num_joints * 3, count).t().contiguous()
    return (
        global_rotations.view(*batch_shape, num_joints, 3, 3),
        joint_positions.view(*batch_shape, num_joints, 3),
    )


def inverse_kinematics(global_rotations: torch.Tensor, parents: Sequence[int]) -> torch.Tensor:
    """Return local rotations ``(..., J, 3, 3)`` from global rotations ``(..., J, 3, 3)``.

    ``local[j] = global[parent(j)]^T @ global[j]``; the root keeps its global rotation.
    """
    parents = tuple(int(p) for p in parents)
    if global_rotations.shape[-3:] != (len(parents), 3, 3):
        raise ValueError(
            f"global_rotations must have shape (..., {len(parents)}, 3, 3), got {tuple(global_rotations.shape)}."
        )
    parent_index = [max(p, 0) for p in parents]
    parent_rotations = global_rotations[..., parent_index, :, :]
    local = parent_rotations.transpose(-1, -2) @ global_rotations
    return torch.cat((global_rotations[..., :1, :, :], local[..., 1:, :, :]), dim=-3)
