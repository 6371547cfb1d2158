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
