import math

import numpy as np
import pytest
import torch

from both2hands.checkpoint import ModelConfig, read_model_config
from both2hands.geometry.joint_limits import check_joint_limits, joint_limits_of, limit_hand_pose


def test_limits_are_the_largest_angle_of_each_joint_plus_the_margin():
    a = np.zeros((2, 30, 3))
    a[0, 3] = [0.0, 0.0, math.radians(50)]
    b = np.zeros((4, 30, 3))
    b[2, 3] = [math.radians(30), 0.0, 0.0]
    b[1, 29] = [0.0, math.radians(-90), 0.0]
    limits = joint_limits_of([a, b, np.zeros((0, 30, 3))], margin=10.0)
    assert limits[3] == pytest.approx(60.0) and limits[29] == pytest.approx(100.0)
    assert limits[0] == pytest.approx(10.0)  # a joint that never moves may still turn 10 degrees
    far = np.zeros((1, 30, 3))
    far[0, 0] = [math.radians(175), 0.0, 0.0]
    assert joint_limits_of([far])[0] == 180.0  # never more than a half turn


def test_limiting_shortens_long_rotations_about_their_own_axis_and_keeps_the_rest():
    limits = [40.0] * 30
    pose = torch.zeros(5, 30, 3, dtype=torch.float64)
    # 100 degrees about (0.6, -0.8, 0)
    pose[:, 0] = torch.tensor([0.6, -0.8, 0.0]) * math.radians(100)
    pose[:, 1] = torch.tensor([0.0, 0.0, math.radians(25)])  # within the limit
    limited = limit_hand_pose(pose, limits)
    expected = torch.tensor([0.6, -0.8, 0.0], dtype=torch.float64) * math.radians(40)
    torch.testing.assert_close(limited[:, 0], expected.expand(5, 3))
    torch.testing.assert_close(limited[:, 1:], pose[:, 1:])
    assert limit_hand_pose(pose, None) is pose


@pytest.mark.parametrize(
    "limits, message",
    [
        ([30.0] * 29, "30 angles"),
        ([30.0] * 29 + [0.0], r"joint_limits\[29\]"),
        ([200.0] * 30, "180"),
    ],
)
def test_bad_limits_are_refused_naming_the_joint(limits, message):
    with pytest.raises(ValueError, match=message):
        check_joint_limits(limits)
    with pytest.raises(ValueError, match=message):
        ModelConfig(joint_limits=tuple(limits))


def test_generated_hands_stay_within_the_model_folders_limits(tiny_model_writer, tmp_path):
    from both2hands import Both2HandsPipeline
    from both2hands.motion.demo import demo_motion

    free = tiny_model_writer(tmp_path / "free")
    limited = tiny_model_writer(tmp_path / "limited", joint_limits=(20.0,) * 30)
    assert read_model_config(limited).joint_limits == (20.0,) * 30
    body = demo_motion(50)
    kwargs = dict(text="make a fist", body=body, num_steps=3, seed=1, show_progress=False)
    hands_free = Both2HandsPipeline.from_pretrained(free)(**kwargs).motions[0].hand_pose
    hands_limited = Both2HandsPipeline.from_pretrained(limited)(**kwargs).motions[0].hand_pose
    free_angles = np.degrees(np.linalg.norm(hands_free, axis=-1))
    limited_angles = np.degrees(np.linalg.norm(hands_limited, axis=-1))
    assert free_angles.max() > 20.0  # the random networks do exceed the limit
    assert limited_angles.max() <= 20.0 + 1e-4
    within = free_angles <= 20.0
    np.testing.assert_allclose(hands_limited[within], hands_free[within], atol=1e-5)
