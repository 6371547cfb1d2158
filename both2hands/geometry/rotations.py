"""Rotation conversions between axis-angle, rotation matrices, 6D and unit quaternions.

Every function is batched over any leading shape ``(...)``, keeps the input dtype and device, and
is differentiable with finite gradients everywhere, including the identity and angles near π.

Conventions (pinned by tests):

- Rotation matrices act on column vectors: ``v' = R @ v``.
- Axis-angle (rotation vector) ``(..., 3)``: unit axis times angle in radians.
- 6D ``(..., 6)``: the first two **rows** of the rotation matrix, ``[R[0, :], R[1, :]]`` (the
  pytorch3d convention used by BOTH2Hands). Decoding uses Gram-Schmidt on the two rows (Zhou et al.,
  "On the Continuity of Rotation Representations in Neural Networks", CVPR 2019).
- Quaternions ``(..., 4)``: scalar-last ``(x, y, z, w)``, as in ``roma`` and ``scipy``.

Every conversion is written here (the tests compare them with ``roma``, which is not imported:
importing it imports ``torch._dynamo``, which takes longer than a whole generation).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = [
    "axis_angle_to_matrix",
    "axis_angle_to_quaternion",
    "geodesic_angle",
    "matrix_to_axis_angle",
    "matrix_to_quaternion",
    "matrix_to_rot6d",
    "quaternion_conjugate",
    "quaternion_multiply",
    "quaternion_to_axis_angle",
    "quaternion_to_matrix",
    "rot6d_to_matrix",
]


def _check_last(x: torch.Tensor, shape: tuple[int, ...], what: str) -> None:
    if x.shape[x.dim() - len(shape) :] != shape:
        raise ValueError(
            f"Invalid {what} shape {tuple(x.shape)}; expected (..., {', '.join(map(str, shape))})."
        )


def axis_angle_to_matrix(axis_angle: torch.Tensor) -> torch.Tensor:
    """Return rotation matrices ``(..., 3, 3)`` for rotation vectors ``(..., 3)``."""
    _check_last(axis_angle, (3,), "axis-angle")
    return _unit_quaternion_to_matrix(axis_angle_to_quaternion(axis_angle))


def matrix_to_quaternion(matrix: torch.Tensor) -> torch.Tensor:
    """Return unit quaternions ``(..., 4)`` (x, y, z, w) with ``w >= 0`` for matrices ``(..., 3, 3)``."""
    _check_last(matrix, (3, 3), "rotation matrix")
    quat = _matrix_to_unit_quaternion(matrix)
    return torch.where(quat[..., 3:] < 0, -quat, quat)


def _matrix_to_unit_quaternion(matrix: torch.Tensor) -> torch.Tensor:
    """Return a unit quaternion (x, y, z, w) of either sign for each matrix ``(..., 3, 3)``.

    Of the four ways to read a quaternion off a rotation matrix (from ``4 w² = 1 + trace`` or from
    ``4 q_i² = 1 + 2 R_ii - trace``), each row uses the one whose pivot is largest, so that it
    never divides by a small number (Shepperd, "Quaternion from rotation matrix", 1978).
    """
    m = matrix
    diagonal = torch.diagonal(m, dim1=-2, dim2=-1)
    trace = diagonal.sum(-1, keepdim=True)
    # Candidate c (c = 0, 1, 2: pivot on x, y, z; c = 3: pivot on w), unnormalised, (..., 4, 4).
    by_x = torch.stack(
        (
            1 + 2 * m[..., 0, 0] - trace[..., 0],
            m[..., 1, 0] + m[..., 0, 1],
            m[..., 2, 0] + m[..., 0, 2],
            m[..., 2, 1] - m[..., 1, 2],
        ),
        dim=-1,
    )
    by_y = torch.stack(
        (
            m[..., 1, 0] + m[..., 0, 1],
            1 + 2 * m[..., 1, 1] - trace[..., 0],
            m[..., 2, 1] + m[..., 1, 2],
            m[..., 0, 2] - m[..., 2, 0],
        ),
        dim=-1,
    )
    by_z = torch.stack(
        (
            m[..., 2, 0] + m[..., 0, 2],
            m[..., 2, 1] + m[..., 1, 2],
            1 + 2 * m[..., 2, 2] - trace[..., 0],
            m[..., 1, 0] - m[..., 0, 1],
        ),
        dim=-1,
    )
    by_w = torch.stack(
        (
            m[..., 2, 1] - m[..., 1, 2],
            m[..., 0, 2] - m[..., 2, 0],
            m[..., 1, 0] - m[..., 0, 1],
            1 + trace[..., 0],
        ),
        dim=-1,
    )
    candidates = torch.stack((by_x, by_y, by_z, by_w), dim=-2)
    choice = torch.cat((diagonal, trace), dim=-1).argmax(dim=-1)
    index = choice[..., None, None].expand(*choice.shape, 1, 4)
    return F.normalize(candidates.gather(-2, index)[..., 0, :], dim=-1)


def quaternion_to_matrix(quaternion: torch.Tensor) -> torch.Tensor:
    """Return rotation matrices ``(..., 3, 3)`` for quaternions ``(..., 4)`` (x, y, z, w), normalised first."""
    _check_last(quaternion, (4,), "quaternion")
    return _unit_quaternion_to_matrix(F.normalize(quaternion, dim=-1))


def _unit_quaternion_to_matrix(quaternion: torch.Tensor) -> torch.Tensor:
    """Return the rotation matrices ``(..., 3, 3)`` of unit quaternions ``(..., 4)`` (x, y, z, w)."""
    x, y, z, w = quaternion.unbind(-1)
    rows = (
        (1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        (2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        (2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )
    return torch.stack([torch.stack(row, dim=-1) for row in rows], dim=-2)


def quaternion_multiply(first: torch.Tensor, second: torch.Tensor) -> torch.Tensor:
    """Return the Hamilton products ``first ⊗ second`` ``(..., 4)`` of quaternions (x, y, z, w).

    The product rotates by ``second`` first, then by ``first`` (as matrices ``R1 @ R2``).
    """
    _check_last(first, (4,), "quaternion")
    _check_last(second, (4,), "quaternion")
    vector_a, scalar_a = first[..., :3], first[..., 3:]
    vector_b, scalar_b = second[..., :3], second[..., 3:]
    vector = (
        scalar_a * vector_b + scalar_b * vector_a + torch.linalg.cross(vector_a, vector_b, dim=-1)
    )
    scalar = scalar_a * scalar_b - (vector_a * vector_b).sum(-1, keepdim=True)
    return torch.cat((vector, scalar), dim=-1)


def quaternion_conjugate(quaternion: torch.Tensor) -> torch.Tensor:
    """Return the conjugates ``(..., 4)`` (the inverse rotations of unit quaternions)."""
    _check_last(quaternion, (4,), "quaternion")
    return torch.cat((-quaternion[..., :3], quaternion[..., 3:]), dim=-1)


def quaternion_to_axis_angle(quaternion: torch.Tensor) -> torch.Tensor:
    """Return rotation vectors ``(..., 3)`` with angle in ``[0, π]`` for quaternions ``(..., 4)``.

    ``angle = 2 atan2(|v|, |w|)`` with ``axis = sign(w) v / |v|``; near the identity the factor
    ``angle / |v|`` is replaced by its Taylor series so that the gradient stays finite.
    """
    _check_last(quaternion, (4,), "quaternion")
    quaternion = F.normalize(quaternion, dim=-1)
    sign = torch.where(quaternion[..., 3:] < 0, -1.0, 1.0).to(quaternion.dtype)
    vector, scalar = quaternion[..., :3] * sign, quaternion[..., 3:] * sign
    sin_half_sq = (vector * vector).sum(-1, keepdim=True)
    small = sin_half_sq < 1e-10
    sin_half = torch.sqrt(torch.where(small, torch.ones_like(sin_half_sq), sin_half_sq))
    angle = 2.0 * torch.atan2(sin_half, scalar)
    # For small angles: angle / sin(angle / 2) ≈ 2 / w * (1 + |v|^2 / (3 w^2)).
    taylor = 2.0 / scalar * (1.0 + sin_half_sq / (3.0 * scalar * scalar))
    return vector * torch.where(small, taylor, angle / sin_half)


def axis_angle_to_quaternion(axis_angle: torch.Tensor) -> torch.Tensor:
    """Return unit quaternions ``(..., 4)`` (x, y, z, w) for rotation vectors ``(..., 3)``."""
    _check_last(axis_angle, (3,), "axis-angle")
    angle_sq = (axis_angle * axis_angle).sum(-1, keepdim=True)
    small = angle_sq < 1e-10
    angle = torch.sqrt(torch.where(small, torch.ones_like(angle_sq), angle_sq))
    # sin(angle / 2) / angle and cos(angle / 2), by their Taylor series near 0 (finite gradients).
    vector_scale = torch.where(small, 0.5 - angle_sq / 48.0, torch.sin(angle / 2) / angle)
    scalar = torch.where(small, 1.0 - angle_sq / 8.0, torch.cos(angle / 2))
    return torch.cat((axis_angle * vector_scale, scalar), dim=-1)


def matrix_to_axis_angle(matrix: torch.Tensor) -> torch.Tensor:
    """Return rotation vectors ``(..., 3)`` (angle in ``[0, π]``) for matrices ``(..., 3, 3)``."""
    return quaternion_to_axis_angle(matrix_to_quaternion(matrix))


def matrix_to_rot6d(matrix: torch.Tensor) -> torch.Tensor:
    """Return the 6D representation ``(..., 6)``: the first two rows of ``matrix`` ``(..., 3, 3)``."""
    _check_last(matrix, (3, 3), "rotation matrix")
    return matrix[..., :2, :].reshape(*matrix.shape[:-2], 6)


def rot6d_to_matrix(rot6d: torch.Tensor) -> torch.Tensor:
    """Return rotation matrices ``(..., 3, 3)`` whose first two rows are Gram-Schmidt of ``rot6d``.

    ``rot6d`` ``(..., 6)`` holds two row vectors ``a1 = rot6d[..., :3]`` and ``a2 = rot6d[..., 3:]``;
    row 1 is ``a1 / |a1|``, row 2 is ``a2`` minus its projection on row 1, normalised, and row 3 is
    their cross product. Any input that is not degenerate gives a proper rotation.
    """
    _check_last(rot6d, (6,), "6D rotation")
    first = F.normalize(rot6d[..., :3], dim=-1)
    second = rot6d[..., 3:]
    second = F.normalize(second - (first * second).sum(-1, keepdim=True) * first, dim=-1)
    third = torch.linalg.cross(first, second, dim=-1)
    return torch.stack((first, second, third), dim=-2)


def geodesic_angle(rotation_a: torch.Tensor, rotation_b: torch.Tensor) -> torch.Tensor:
    """Return the angle in radians ``(...)`` of ``rotation_a^T rotation_b`` for matrices ``(..., 3, 3)``."""
    _check_last(rotation_a, (3, 3), "rotation matrix")
    _check_last(rotation_b, (3, 3), "rotation matrix")
    relative = rotation_a.transpose(-1, -2) @ rotation_b
    return matrix_to_axis_angle(relative).norm(dim=-1)
