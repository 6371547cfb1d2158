"""The hand-written rotation conversions against ``roma`` (the library they replace)."""

import math

import pytest
import roma
import torch

from both2hands.geometry.rotations import (
    axis_angle_to_matrix,
    axis_angle_to_quaternion,
    matrix_to_axis_angle,
    matrix_to_quaternion,
    quaternion_conjugate,
    quaternion_multiply,
    quaternion_to_matrix,
)


def _rotation_vectors(count: int = 500) -> torch.Tensor:
    generator = torch.Generator().manual_seed(0)
    axes = torch.nn.functional.normalize(torch.randn(count, 3, generator=generator), dim=-1)
    # Angles over [0, π], plus the identity, tiny angles and angles at π.
    angles = torch.rand(count, 1, generator=generator, dtype=torch.float64) * math.pi
    angles[:5] = torch.tensor([0.0, 1e-9, 1e-6, math.pi, math.pi - 1e-7]).unsqueeze(-1)
    return axes.double() * angles


def test_axis_angle_to_matrix_and_quaternion_match_roma():
    vectors = _rotation_vectors()
    torch.testing.assert_close(
        axis_angle_to_matrix(vectors), roma.rotvec_to_rotmat(vectors), atol=1e-12, rtol=0
    )
    torch.testing.assert_close(
        axis_angle_to_quaternion(vectors), roma.rotvec_to_unitquat(vectors), atol=1e-12, rtol=0
    )


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_matrix_to_quaternion_matches_roma_up_to_sign(dtype):
    matrices = roma.rotvec_to_rotmat(_rotation_vectors()).to(dtype)
    ours = matrix_to_quaternion(matrices)
    reference = roma.rotmat_to_unitquat(matrices)
    reference = torch.where(reference[..., 3:] < 0, -reference, reference)
    # At π the sign is a free choice (w = 0); compare the rotations there.
    tolerance = 1e-6 if dtype == torch.float32 else 1e-12
    torch.testing.assert_close(roma.unitquat_to_rotmat(ours), matrices, atol=tolerance * 10, rtol=0)
    regular = reference[..., 3] > 1e-3
    torch.testing.assert_close(ours[regular], reference[regular], atol=tolerance, rtol=0)
    assert torch.all(ours[..., 3] >= 0)


def test_quaternion_to_matrix_and_products_match_roma():
    generator = torch.Generator().manual_seed(1)
    first = torch.randn(200, 4, generator=generator, dtype=torch.float64)
    second = torch.randn(200, 4, generator=generator, dtype=torch.float64)
    torch.testing.assert_close(
        quaternion_to_matrix(first),
        roma.unitquat_to_rotmat(torch.nn.functional.normalize(first, dim=-1)),
        atol=1e-12,
        rtol=0,
    )
    torch.testing.assert_close(
        quaternion_multiply(first, second), roma.quat_product(first, second), atol=1e-12, rtol=0
    )
    torch.testing.assert_close(quaternion_conjugate(first), roma.quat_conjugation(first))
    # The product composes rotations as matrices do: R(q1 ⊗ q2) = R(q1) R(q2).
    torch.testing.assert_close(
        quaternion_to_matrix(quaternion_multiply(first, second)),
        quaternion_to_matrix(first) @ quaternion_to_matrix(second),
        atol=1e-12,
        rtol=0,
    )


def test_round_trip_and_gradients_at_identity_and_pi():
    vectors = _rotation_vectors(50).requires_grad_(True)
    back = matrix_to_axis_angle(axis_angle_to_matrix(vectors))
    regular = vectors.detach().norm(dim=-1) < math.pi - 1e-3
    torch.testing.assert_close(back[regular], vectors[regular], atol=1e-9, rtol=0)
    back.sum().backward()
    assert torch.isfinite(vectors.grad).all()
