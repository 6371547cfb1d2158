import numpy as np
import pytest
import torch

from both2hands.geometry import (
    LEFT_HAND_JOINTS,
    LEFT_WRIST,
    Skeleton,
    axis_angle_to_matrix,
    global_features,
    hand_pose_from_global,
    local_hand_features,
    matrix_to_rot6d,
    motion_features,
    project_hands,
)


@pytest.fixture(scope="module")
def real_clip(amass_sample_path):
    """Return local rotations (T, 52, 3, 3) and translation (T, 3) of the real AMASS sample."""
    with np.load(amass_sample_path) as data:
        poses, trans = data["poses"][::4], data["trans"][::4]
    rotations = axis_angle_to_matrix(torch.as_tensor(poses, dtype=torch.float64).reshape(-1, 52, 3))
    return rotations, torch.as_tensor(trans, dtype=torch.float64)


def test_feature_shapes_and_layout(real_clip):
    rotations, trans = real_clip
    skeleton = Skeleton.default()
    features = motion_features(rotations, skeleton, trans)
    frames = rotations.shape[0]
    assert features.body_global.shape == (frames, 22, 9)
    assert features.hands_global.shape == (frames, 30, 9)
    assert features.hands_local.shape == (frames, 30, 9)
    full = global_features(rotations, skeleton, trans)
    torch.testing.assert_close(features.hands_global, full[:, 22:])
    # Local rotations are stored as 6D of the hands' own joint rotations.
    torch.testing.assert_close(features.hands_local[..., 3:], matrix_to_rot6d(rotations[:, 22:]))


def test_projecting_local_hands_onto_own_body_reproduces_global_hands(real_clip):
    rotations, trans = real_clip
    skeleton = Skeleton.default()
    features = motion_features(rotations, skeleton, trans)
    projected = project_hands(features.body_global, features.hands_local, skeleton)
    torch.testing.assert_close(projected, features.hands_global, atol=1e-9, rtol=0)


def test_projection_keeps_root_translation(real_clip):
    rotations, trans = real_clip
    skeleton = Skeleton.default()
    shift = torch.tensor([1.5, -0.2, 3.0], dtype=torch.float64)
    body = motion_features(rotations, skeleton, trans + shift).body_global
    hands_local = local_hand_features(rotations, skeleton)
    moved = project_hands(body, hands_local, skeleton)
    still = project_hands(
        motion_features(rotations, skeleton, trans).body_global, hands_local, skeleton
    )
    torch.testing.assert_close(moved[..., :3], still[..., :3] + shift)
    torch.testing.assert_close(moved[..., 3:], still[..., 3:])


def test_local_hands_do_not_depend_on_body_pose_or_translation(real_clip):
    rotations, _ = real_clip
    skeleton = Skeleton.default()
    other_body = rotations.clone()
    other_body[:, :22] = axis_angle_to_matrix(
        torch.randn(rotations.shape[0], 22, 3, dtype=torch.float64)
    )
    torch.testing.assert_close(
        local_hand_features(other_body, skeleton), local_hand_features(rotations, skeleton)
    )


def test_local_hand_positions_are_wrist_relative_with_identity_wrist():
    skeleton = Skeleton.default()
    rotations = torch.eye(3, dtype=torch.float64).expand(52, 3, 3).clone()
    local = local_hand_features(rotations, skeleton)
    rest = skeleton.rest_joints()
    torch.testing.assert_close(local[:15, :3], rest[LEFT_HAND_JOINTS] - rest[LEFT_WRIST])


def test_projection_broadcasts_samples_over_one_body(real_clip):
    rotations, trans = real_clip
    skeleton = Skeleton.default()
    features = motion_features(rotations, skeleton, trans)
    samples = features.hands_local.expand(3, *features.hands_local.shape)
    projected = project_hands(features.body_global, samples, skeleton)
    assert projected.shape == (3, *features.hands_global.shape)
    torch.testing.assert_close(projected[2], features.hands_global, atol=1e-9, rtol=0)


def test_projection_shape_errors():
    skeleton = Skeleton.default()
    with pytest.raises(ValueError, match="body_global"):
        project_hands(torch.zeros(4, 21, 9), torch.zeros(4, 30, 9), skeleton)
    with pytest.raises(ValueError, match="hands_local"):
        project_hands(torch.zeros(4, 22, 9), torch.zeros(4, 30, 6), skeleton)


def test_hand_pose_from_global_inverts_forward_kinematics():
    """Global hands and body of random local rotations (FK) give back the hand joints' local
    axis-angle, for several samples of hands on one body."""
    generator = torch.Generator().manual_seed(3)
    axes = torch.nn.functional.normalize(torch.randn(2, 6, 52, 3, generator=generator), dim=-1)
    angles = torch.rand(2, 6, 52, 1, generator=generator) * 2.5  # below π: axis-angle is unique
    local = axes * angles
    local[1, :, :22] = local[0, :, :22]  # two samples of hands on the same body
    full = global_features(axis_angle_to_matrix(local), Skeleton.default())  # (2, 6, 52, 9)
    recovered = hand_pose_from_global(full[:, :, 22:].float(), full[0, :, :22].float())
    assert recovered.dtype == torch.float64 and recovered.shape == (2, 6, 30, 3)
    torch.testing.assert_close(recovered, local[:, :, 22:].double(), atol=1e-4, rtol=0)
