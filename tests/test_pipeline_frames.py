"""Frames: the same body placed anywhere, facing anywhere, Y-up or Z-up, gets the same hands."""

import math

import numpy as np
import pytest
import torch

from both2hands.geometry import axis_angle_to_matrix, geodesic_angle
from both2hands.motion.demo import demo_motion
from both2hands.pipeline import Both2HandsPipeline


def _yaw(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _same_rotations(actual: np.ndarray, expected: np.ndarray, degrees: float = 0.01) -> bool:
    """Whether two hand poses ``(..., 90)`` are the same rotations (axis-angle near pi wraps)."""
    a = axis_angle_to_matrix(torch.as_tensor(actual.reshape(-1, 3)))
    b = axis_angle_to_matrix(torch.as_tensor(expected.reshape(-1, 3)))
    return bool(np.degrees(geodesic_angle(a, b).max().item()) < degrees)


def _hands(pipe, body) -> np.ndarray:
    return pipe(text="make a fist", body=body, seed=5, sampler="ddim", num_steps=2).hand_pose


@pytest.fixture(scope="module")
def canonical_pipe(tmp_path_factory, tiny_model_writer):
    folder = tiny_model_writer(tmp_path_factory.mktemp("canonical") / "model", frame="canonical")
    return Both2HandsPipeline.from_pretrained(folder)


def test_canonical_model_sees_the_same_body_anywhere(canonical_pipe):
    clip = demo_motion(100)  # longer than the 40-frame window: several windows, cross-faded
    expected = _hands(canonical_pipe, clip)
    for angle, shift in [(1.1, (3.0, 0.0, -2.0)), (-2.8, (-7.5, 0.3, 12.0))]:
        moved = clip.moved(_yaw(angle), np.array(shift))
        assert not np.allclose(moved.root_translation, clip.root_translation)
        assert _same_rotations(_hands(canonical_pipe, moved), expected)
        z_up = moved.in_up_axis("z")
        assert z_up.up_axis == "z" and z_up.detect_up_axis()[0] == "z"
        assert _same_rotations(_hands(canonical_pipe, z_up), expected)


def test_world_model_turns_z_up_bodies_upright(tiny_model_folder):
    pipe = Both2HandsPipeline.from_pretrained(tiny_model_folder)
    clip = demo_motion(50)
    expected = _hands(pipe, clip)
    assert _same_rotations(_hands(pipe, clip.in_up_axis("z")), expected)
    # Told the wrong up axis, the body lies on its back and the hands differ.
    wrong = clip.in_up_axis("z").__class__(**{**vars(clip.in_up_axis("z")), "up_axis": "y"})
    assert not _same_rotations(_hands(pipe, wrong), expected, degrees=1.0)


def test_output_keeps_the_input_frame(canonical_pipe):
    z_up = demo_motion(30).moved(_yaw(0.4), np.array([1.0, 2.0, 3.0])).in_up_axis("z")
    result = canonical_pipe(text="wave", body=z_up, sampler="ddim", num_steps=2)
    motion = result.motions[0]
    assert motion.up_axis == "z"
    np.testing.assert_array_equal(motion.root_orient, z_up.root_orient)
    np.testing.assert_array_equal(motion.root_translation, z_up.root_translation)


def test_hands_resampled_to_the_inputs_rate_stay_within_the_joint_limits():
    import numpy as np

    from both2hands.motion import resample
    from both2hands.motion.demo import demo_motion
    from both2hands.pipeline import hands_at_rate

    at_model_rate = demo_motion(8)  # 30 fps
    hands = np.zeros((8, 30, 3))
    hands[:, 4, 0] = np.radians(100.0) * np.array([1, -1] * 4)  # a joint bent back and forth
    generated = at_model_rate.with_hands(hands)
    target = resample(at_model_rate, 120.0)
    angles = lambda pose: np.degrees(np.linalg.norm(pose, axis=-1))  # noqa: E731
    # Between +100° and -100° about one axis the shortest arc passes 180°.
    assert angles(hands_at_rate(generated, target, None)).max() > 170.0
    limited = hands_at_rate(generated, target, [110.0] * 30)
    assert limited.shape == (target.num_frames, 30, 3)
    assert angles(limited).max() <= 110.0 + 1e-6
    np.testing.assert_allclose(limited[::4][:, 5:], 0.0)  # other joints untouched
    # At the model's own rate nothing is resampled or limited.
    assert hands_at_rate(generated, at_model_rate, [50.0] * 30) is generated.hand_pose
