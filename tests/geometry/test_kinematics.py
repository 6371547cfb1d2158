import pytest
import torch
from smplx.lbs import batch_rigid_transform

from both2hands.geometry import (
    PARENTS,
    Skeleton,
    axis_angle_to_matrix,
    forward_kinematics,
    inverse_kinematics,
    kinematics,
    tree_levels,
)


def _random_rotations(*shape, seed=0, dtype=torch.float64):
    generator = torch.Generator().manual_seed(seed)
    return axis_angle_to_matrix(torch.randn(*shape, 3, generator=generator, dtype=dtype))


def test_fk_equals_smplx_batch_rigid_transform():
    skeleton = Skeleton.default()
    rotations = _random_rotations(16, 52)
    rest = skeleton.rest_joints().expand(16, 52, 3).contiguous()
    expected, _ = batch_rigid_transform(rotations, rest, torch.tensor(PARENTS), dtype=torch.float64)
    _, positions = forward_kinematics(rotations, skeleton.offsets, PARENTS)
    torch.testing.assert_close(positions, expected, atol=1e-5, rtol=0)
    assert (positions - expected).abs().max() < 1e-12


def test_fk_global_rotations_compose_along_the_chain():
    rotations = _random_rotations(52, seed=3)
    global_rotations, _ = forward_kinematics(rotations, Skeleton.default().offsets, PARENTS)
    # left_index3 (24) <- left_index2 (23) <- left_index1 (22) <- left_wrist (20) <- ... <- pelvis.
    chain, joint = [], 24
    while joint != -1:
        chain.append(joint)
        joint = PARENTS[joint]
    expected = torch.eye(3, dtype=torch.float64)
    for joint in reversed(chain):
        expected = expected @ rotations[joint]
    torch.testing.assert_close(global_rotations[24], expected)


def test_root_translation_and_batched_offsets():
    skeleton = Skeleton.default()
    rotations = _random_rotations(2, 5, 52, seed=1)
    translation = torch.randn(2, 5, 3, dtype=torch.float64)
    _, positions = forward_kinematics(rotations, skeleton.offsets, PARENTS)
    _, moved = forward_kinematics(rotations, skeleton.offsets, PARENTS, translation)
    torch.testing.assert_close(moved, positions + translation[..., None, :])
    # Per-sample offsets (..., J, 3) equal to the shared ones give the same result.
    _, per_sample = forward_kinematics(rotations, skeleton.offsets.expand(2, 5, 52, 3), PARENTS)
    torch.testing.assert_close(per_sample, positions)


def test_identity_pose_gives_rest_joints():
    skeleton = Skeleton.default()
    rotations = torch.eye(3, dtype=torch.float64).expand(52, 3, 3)
    _, positions = forward_kinematics(rotations, skeleton.offsets, PARENTS)
    torch.testing.assert_close(positions, skeleton.rest_joints())


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_ik_inverts_fk(dtype):
    rotations = _random_rotations(3, 7, 52, seed=2, dtype=dtype)
    global_rotations, _ = forward_kinematics(rotations, Skeleton.default().offsets, PARENTS)
    tol = 1e-5 if dtype == torch.float32 else 1e-12
    torch.testing.assert_close(
        inverse_kinematics(global_rotations, PARENTS), rotations, atol=tol, rtol=0
    )


def test_fk_is_differentiable():
    rotations = _random_rotations(4, 52, seed=5).requires_grad_(True)
    _, positions = forward_kinematics(rotations, Skeleton.default().offsets, PARENTS)
    positions[..., 51, :].sum().backward()
    assert torch.isfinite(rotations.grad).all()
    # The fingertip of the right thumb does not depend on the left hand's rotations.
    assert rotations.grad[:, 22:37].abs().max() == 0
    assert rotations.grad[:, 49:51].abs().max() > 0


def test_tree_levels_of_smplh():
    levels = tree_levels(PARENTS)
    assert (
        len(levels) == 10
    )  # pelvis -> spine1..3 -> collar -> shoulder -> elbow -> wrist -> 3 finger joints
    visited = sorted(j for joints, _ in levels for j in joints)
    assert visited == list(range(1, 52))
    with pytest.raises(ValueError, match="precede"):
        tree_levels((-1, 2, 0))
    with pytest.raises(ValueError, match="root"):
        tree_levels((0, 0))


def test_shape_errors():
    skeleton = Skeleton.default()
    with pytest.raises(ValueError, match="local_rotations"):
        forward_kinematics(torch.zeros(51, 3, 3), skeleton.offsets, PARENTS)
    with pytest.raises(ValueError, match="root_translation"):
        forward_kinematics(_random_rotations(52), skeleton.offsets, PARENTS, torch.zeros(2))


def test_fk_gradients_match_finite_differences():
    offsets = Skeleton.default().offsets
    rotations = _random_rotations(1, 52, seed=7).requires_grad_(True)
    translation = torch.randn(1, 3, dtype=torch.float64, requires_grad=True)

    def positions_and_rotations(local, trans):
        global_rotations, positions = forward_kinematics(local, offsets, PARENTS, trans)
        return positions, global_rotations

    assert torch.autograd.gradcheck(positions_and_rotations, (rotations, translation))


def test_fk_of_a_multi_axis_batch_equals_smplx_per_row_and_is_contiguous():
    skeleton = Skeleton.default()
    rotations = _random_rotations(3, 5, 52, seed=3, dtype=torch.float32)
    translation = torch.randn(3, 5, 3, generator=torch.Generator().manual_seed(4))
    global_rotations, positions = forward_kinematics(
        rotations, skeleton.offsets, PARENTS, translation
    )
    assert global_rotations.shape == (3, 5, 52, 3, 3) and positions.shape == (3, 5, 52, 3)
    assert global_rotations.is_contiguous() and positions.is_contiguous()
    rest = skeleton.rest_joints().float().expand(15, 52, 3).contiguous()
    expected, transforms = batch_rigid_transform(
        rotations.reshape(15, 52, 3, 3), rest, torch.tensor(PARENTS), dtype=torch.float32
    )
    torch.testing.assert_close(
        positions.reshape(15, 52, 3), expected + translation.reshape(15, 1, 3), atol=1e-5, rtol=0
    )
    torch.testing.assert_close(
        global_rotations.reshape(15, 52, 3, 3), transforms[..., :3, :3], atol=1e-5, rtol=0
    )


def test_fk_over_several_frame_blocks_equals_smplx_with_and_without_autograd():
    # More frames than one internal block, and not a multiple of it: the last block is padded.
    skeleton = Skeleton.default()
    frames = 2 * kinematics._BLOCK_FRAMES + 37
    rotations = _random_rotations(frames, 52, seed=8, dtype=torch.float32)
    rest = skeleton.rest_joints().float().expand(frames, 52, 3).contiguous()
    expected, transforms = batch_rigid_transform(
        rotations, rest, torch.tensor(PARENTS), dtype=torch.float32
    )
    global_rotations, positions = forward_kinematics(rotations, skeleton.offsets, PARENTS)
    torch.testing.assert_close(positions, expected, atol=1e-5, rtol=0)
    torch.testing.assert_close(global_rotations, transforms[..., :3, :3], atol=1e-5, rtol=0)
    tracked_rotations, tracked_positions = forward_kinematics(
        rotations.clone().requires_grad_(True), skeleton.offsets, PARENTS
    )
    assert tracked_positions.requires_grad
    torch.testing.assert_close(tracked_positions.detach(), positions, atol=0, rtol=0)
    torch.testing.assert_close(tracked_rotations.detach(), global_rotations, atol=0, rtol=0)


def _fk_joint_by_joint(local_rotations, offsets, parents):
    rotations, positions = [local_rotations[..., 0, :, :]], [offsets[..., 0, :]]
    for joint in range(1, len(parents)):
        parent_rotation = rotations[parents[joint]]
        positions.append(
            positions[parents[joint]] + (parent_rotation @ offsets[..., joint, :, None])[..., 0]
        )
        rotations.append(parent_rotation @ local_rotations[..., joint, :, :])
    return torch.stack(rotations, dim=-3), torch.stack(positions, dim=-2)


@pytest.mark.parametrize(
    "parents",
    [
        (-1, 0, 0, 1, 2, 1, 0, 6, 6, 3, 7, 4, 8),  # parents that go back and forth within a level
        (-1, 0, 1, 2, 3),  # a chain
        (-1,),  # the root alone
    ],
)
def test_fk_of_other_trees_equals_joint_by_joint_fk(parents):
    generator = torch.Generator().manual_seed(9)
    rotations = _random_rotations(4, len(parents), seed=10)
    offsets = torch.randn(4, len(parents), 3, generator=generator, dtype=torch.float64)
    expected = _fk_joint_by_joint(rotations, offsets, parents)
    for actual, reference in zip(
        forward_kinematics(rotations, offsets, parents), expected, strict=True
    ):
        torch.testing.assert_close(actual, reference, atol=1e-12, rtol=0)
