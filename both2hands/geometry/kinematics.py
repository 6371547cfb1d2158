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


_BLOCK_FRAMES = 1024
"""Most frames in one block of the internal layout: few enough that a block's rows stay in cache
through the transposing copies, enough that each op's work outweighs its dispatch. Chosen by
interleaved timings of 512, 1024 and 2048 on 300 to 30,000 frames (docs/notes/experiments.md)."""


@lru_cache(maxsize=32)
def _level_runs(parents: tuple[int, ...]) -> tuple[tuple[slice, slice], ...]:
    """Return ``(joints, their parents)`` as joint-axis slices, level by level.

    Each level is cut into runs whose joints, and whose parents, are evenly spaced, so that both
    are strided views instead of gathered copies. A parent slice of length 1 stands for a parent
    shared by the whole run (it broadcasts).
    """
    runs = []
    for joints, joint_parents in tree_levels(parents):
        start = 0
        while start < len(joints):
            end = start + 1
            joint_step = parent_step = 0
            if end < len(joints) and joint_parents[end] >= joint_parents[start]:
                joint_step = joints[end] - joints[start]
                parent_step = joint_parents[end] - joint_parents[start]
                while (
                    end + 1 < len(joints)
                    and joints[end + 1] - joints[end] == joint_step
                    and joint_parents[end + 1] - joint_parents[end] == parent_step
                ):
                    end += 1
                end += 1
            runs.append(
                (
                    _strided_slice(joints[start], joint_step, end - start),
                    _strided_slice(joint_parents[start], parent_step, end - start),
                )
            )
            start = end
    return tuple(runs)


def _strided_slice(first: int, step: int, count: int) -> slice:
    if step == 0 or count == 1:
        return slice(first, first + 1)
    return slice(first, first + step * (count - 1) + 1, step)


def _to_blocks(rows: torch.Tensor, block: int, blocks: int) -> torch.Tensor:
    """Return ``(count, width)`` rows as ``(blocks, width, block)``, zero-padded at the end."""
    count, width = rows.shape
    full = count // block
    if full == blocks:
        return rows.reshape(blocks, block, width).transpose(1, 2).contiguous()
    blocked = rows.new_empty(blocks, width, block)
    blocked[:full].copy_(rows[: full * block].reshape(full, block, width).transpose(1, 2))
    rest = count - full * block
    blocked[full, :, :rest].copy_(rows[full * block :].t())
    blocked[full, :, rest:].zero_()
    return blocked


def _from_blocks(blocked: torch.Tensor, count: int) -> torch.Tensor:
    """Return ``(blocks, width, block)`` as the first ``count`` rows ``(count, width)``."""
    blocks, width, block = blocked.shape
    rows = blocked.new_empty(count, width)
    full = count // block
    rows[: full * block].view(full, block, width).copy_(blocked[:full].transpose(1, 2))
    if full < blocks:
        rows[full * block :].copy_(blocked[full, :, : count - full * block].t())
    return rows


def _compose(
    parent_rotations: torch.Tensor,
    parent_positions: torch.Tensor,
    child_local: torch.Tensor,
    child_bones: torch.Tensor,
    rotations: torch.Tensor,
    positions: torch.Tensor,
    tracked: bool,
) -> None:
    """Write a run's global rotations and positions into the views ``rotations``, ``positions``.

    ``R = R_parent @ R_local`` and ``p = p_parent + R_parent @ o``. Shapes: rotations ``(blocks, k, 3, 3, block)``, positions and bones ``(blocks, k, 3, block)``,
    any of them with size-1 axes that broadcast. ``tracked``: autograd records the ops, which
    rules out ``out=``.
    """
    # Columns j of R_parent against rows j of R_local: three broadcast multiply-adds over long
    # contiguous rows of the batch.
    parent_columns = parent_rotations.unsqueeze(4).unbind(3)  # (..., 3, 1, block) each
    child_rows = child_local.unsqueeze(2).unbind(3)  # (..., 1, 3, block) each
    position_columns = parent_rotations.unbind(3)  # (..., 3, block) each
    bone_components = child_bones.unsqueeze(2).unbind(3)  # (..., 1, block) each
    if tracked:
        rotations.copy_(parent_columns[0] * child_rows[0])
        positions.copy_(torch.addcmul(parent_positions, position_columns[0], bone_components[0]))
    else:
        torch.mul(parent_columns[0], child_rows[0], out=rotations)
        torch.addcmul(parent_positions, position_columns[0], bone_components[0], out=positions)
    for j in (1, 2):
        rotations.addcmul_(parent_columns[j], child_rows[j])
        positions.addcmul_(position_columns[j], bone_components[j])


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

    Internally the frames are cut into blocks with the frame axis last, ``(blocks, J, 3, 3,
    block)``: there the 3×3 products of a level are a few broadcast multiply-adds over contiguous
    rows, much faster on a CPU than batched ``matmul`` on millions of tiny matrices, and the two
    transposing copies (in and out) stay cache-friendly. Joints keep their own order; each level
    reads its joints and their parents as strided views (``_level_runs``) and writes in place.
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
    frames = local_rotations.reshape(-1, num_joints * 9)
    count = frames.shape[0]
    blocks = max(1, -(-count // _BLOCK_FRAMES))
    block = max(1, -(-count // blocks))
    local = _to_blocks(frames, block, blocks).view(blocks, num_joints, 3, 3, block)
    offsets = offsets.to(local_rotations)
    if offsets.dim() == 2:
        bones = offsets[None, :, :, None]  # (1, J, 3, 1), broadcast over the frames
    else:
        bones = offsets.expand(*batch_shape, num_joints, 3).reshape(count, num_joints * 3)
        bones = _to_blocks(bones, block, blocks).view(blocks, num_joints, 3, block)
    tracked = torch.is_grad_enabled() and (
        local_rotations.requires_grad
        or offsets.requires_grad
        or (root_translation is not None and root_translation.requires_grad)
    )

    rotations = torch.empty_like(local)
    positions = local.new_empty(blocks, num_joints, 3, block)
    rotations[:, 0] = local[:, 0]
    positions[:, 0] = bones[:, 0]
    if root_translation is not None:
        translation = root_translation.to(local_rotations).expand(*batch_shape, 3).reshape(count, 3)
        positions[:, 0] += _to_blocks(translation, block, blocks)
    for joints, joint_parents in _level_runs(parents):
        parent_rotations = rotations[:, joint_parents]
        if tracked:
            # Autograd keeps the parents for the backward pass; later in-place writes to
            # `rotations` would invalidate a view.
            parent_rotations = parent_rotations.clone()
        _compose(
            parent_rotations,
            positions[:, joint_parents],
            local[:, joints],
            bones[:, joints],
            rotations[:, joints],
            positions[:, joints],
            tracked,
        )
    global_rotations = _from_blocks(rotations.view(blocks, num_joints * 9, block), count)
    joint_positions = _from_blocks(positions.view(blocks, num_joints * 3, block), count)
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
