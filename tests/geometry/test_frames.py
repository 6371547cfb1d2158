"""Up axes and canonical frames: detection, the Z-up turn, invariance to place and heading."""

import math

import pytest
import torch

from both2hands.geometry import Skeleton, axis_angle_to_matrix, motion_features
from both2hands.geometry.frames import canonical_frames, detect_up_axis, up_axis_rotation


def _body(frames: int = 5, seed: int = 0) -> torch.Tensor:
    """Global features ``(frames, 52, 9)`` of a random pose, Y-up, standing near the origin."""
    generator = torch.Generator().manual_seed(seed)
    local = axis_angle_to_matrix(0.3 * torch.randn(frames, 52, 3, generator=generator))
    local[:, 0] = torch.eye(3)
    features = motion_features(local, Skeleton.default(), torch.zeros(frames, 3))
    return type(features)(**{k: v.double() for k, v in vars(features).items()})


def _turn(features: torch.Tensor, rotation: torch.Tensor, shift: torch.Tensor) -> torch.Tensor:
    """Move global features rigidly: ``R x + shift``, ``R M``."""
    from both2hands.geometry.rotations import matrix_to_rot6d, rot6d_to_matrix

    positions = features[..., :3] @ rotation.T + shift
    return torch.cat(
        (positions, matrix_to_rot6d(rotation @ rot6d_to_matrix(features[..., 3:]))), -1
    )


def _yaw(angle: float) -> torch.Tensor:
    c, s = math.cos(angle), math.sin(angle)
    return torch.tensor([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]], dtype=torch.float64)


def test_z_up_turn_sends_z_to_y():
    rotation = up_axis_rotation("z")
    torch.testing.assert_close(
        rotation @ torch.tensor([0.0, 0.0, 1.0], dtype=torch.float64),
        torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64),
    )
    assert torch.det(rotation) == pytest.approx(1.0)
    torch.testing.assert_close(up_axis_rotation("y"), torch.eye(3, dtype=torch.float64))
    with pytest.raises(ValueError, match="up axis must be one of y, z"):
        up_axis_rotation("x")


def test_detects_the_up_axis_of_y_up_and_z_up_bodies():
    features = _body()
    body = torch.cat((features.body_global, features.hands_global), dim=-2)
    axis, share = detect_up_axis(body[..., :3])
    assert axis == "y" and share > 0.9
    z_up = _turn(body, up_axis_rotation("z").T, torch.zeros(3, dtype=torch.float64))
    axis, share = detect_up_axis(z_up[..., :3])
    assert axis == "z" and share > 0.9


def test_canonical_body_is_the_same_wherever_and_however_it_stands():
    body = _body(6, seed=1).body_global
    reference = canonical_frames(body).apply(body)
    torch.testing.assert_close(
        reference[0, 0, :3], torch.zeros(3, dtype=torch.float64), atol=1e-9, rtol=0
    )
    for angle, shift, up in [
        (0.7, (3.0, 0.0, -2.0), "y"),
        (-2.5, (0.4, 1.3, 9.0), "y"),
        (1.9, (1.0, 2.0, 0.8), "z"),
    ]:
        rotation = _yaw(angle)
        if up == "z":
            rotation = up_axis_rotation("z").T @ rotation  # Y-up body given in a Z-up file
        moved = _turn(body, rotation, torch.tensor(shift, dtype=torch.float64))
        frame = canonical_frames(moved, up)
        torch.testing.assert_close(frame.apply(moved), reference, atol=1e-9, rtol=0)
        torch.testing.assert_close(frame.undo(frame.apply(moved)), moved, atol=1e-9, rtol=0)


def test_one_frame_per_window_of_a_batch():
    body = _body(4, seed=2).body_global
    windows = torch.stack(
        (body, _turn(body, _yaw(1.0), torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64)))
    )
    frame = canonical_frames(windows)
    assert frame.rotation.shape == (2, 3, 3) and frame.origin.shape == (2, 3)
    canonical = frame.apply(windows)
    torch.testing.assert_close(canonical[0], canonical[1], atol=1e-9, rtol=0)
