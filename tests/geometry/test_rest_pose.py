import numpy as np

from both2hands.geometry.rest_pose import rest_body_pose
from both2hands.motion.synthetic.body import ARM_TARGETS, arm_rotations


def test_rest_pose_is_the_synthetic_generators_rest_posture():
    expected = np.zeros((21, 3))
    for side, joints in (("left", (13, 16, 18, 20)), ("right", (14, 17, 19, 21))):
        # collar, shoulder, elbow, wrist of the generator's "rest" arm target
        expected[[joint - 1 for joint in joints]] = arm_rotations(
            np.array(ARM_TARGETS["rest"]), side
        )
    np.testing.assert_allclose(rest_body_pose(), expected, atol=1e-9)


def test_rest_pose_hangs_the_arms_down_and_leaves_the_legs_and_spine_alone():
    pose = rest_body_pose()
    assert pose.shape == (21, 3)
    # shoulders turned about 82 degrees (arms down from the T-pose), mirrored left/right
    angles = np.degrees(np.linalg.norm(pose, axis=1))
    assert 75 < angles[15] < 90 and abs(angles[15] - angles[16]) < 1e-9
    np.testing.assert_allclose(pose[15] * [1, -1, -1], pose[16])
    assert not pose[:12].any()  # hips, knees, spine, neck: zero
