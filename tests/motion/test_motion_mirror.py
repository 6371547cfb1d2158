"""Left–right mirroring (``mirror_motion``, ``mirror_text``): geometry, labels and texts."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from both2hands.evaluation import GESTURE_NAMES, classify_gestures
from both2hands.geometry import JOINT_NAMES, PARENTS, Skeleton, forward_kinematics
from both2hands.motion import mirror_motion, mirror_text
from both2hands.motion.mirror import MIRRORED_JOINTS
from both2hands.motion.synthetic.shapes import (
    KEY_COORDINATES,
    coordinates_to_axis_angle,
    key_index,
)


def _labelled(random_motion, frames=12):
    labels = np.stack((np.arange(frames) % 3, np.full(frames, 7)), axis=1).astype(np.int8)
    return random_motion(
        frames,
        texts={"hand": ["The left hand waves; the Right hand stays still."]},
        extras={"gesture_labels": labels, "mocap_framerate": np.array(120.0)},
    )


def test_twins_pair_left_with_right_and_keep_the_midline():
    assert JOINT_NAMES[MIRRORED_JOINTS[JOINT_NAMES.index("left_wrist")]] == "right_wrist"
    assert JOINT_NAMES[MIRRORED_JOINTS[JOINT_NAMES.index("right_thumb3")]] == "left_thumb3"
    assert MIRRORED_JOINTS[JOINT_NAMES.index("spine2")] == JOINT_NAMES.index("spine2")
    assert all(MIRRORED_JOINTS[twin] == joint for joint, twin in enumerate(MIRRORED_JOINTS))


def test_mirroring_twice_gives_the_clip_back(random_motion):
    motion = _labelled(random_motion)
    back = mirror_motion(mirror_motion(motion))
    np.testing.assert_array_equal(back.poses, motion.poses)
    np.testing.assert_array_equal(back.root_translation, motion.root_translation)
    np.testing.assert_array_equal(back.extras["gesture_labels"], motion.extras["gesture_labels"])
    assert back.texts == motion.texts


@pytest.mark.parametrize("pelvis_x", [0.0, 0.1])
def test_mirrored_joints_are_the_reflection_of_the_original(random_motion, pelvis_x):
    # The default skeleton is left-right symmetric about its pelvis, so forward kinematics of
    # the mirrored clip must put each joint where its twin's reflection across x = 0 is, with
    # the global rotation M R M (M = diag(-1, 1, 1)); also when the pelvis rests off x = 0.
    offsets = Skeleton.default().offsets.clone()
    offsets[0, 0] = pelvis_x
    skeleton = Skeleton(offsets=offsets, source="test")
    motion = _labelled(random_motion)
    mirrored = mirror_motion(motion, skeleton)

    def kinematics(clip):
        translation = torch.as_tensor(clip.root_translation)
        return forward_kinematics(
            clip.local_rotations(torch.float64), skeleton.offsets, PARENTS, translation
        )

    (rotations, joints), (mirrored_rotations, mirrored_joints) = (
        kinematics(motion),
        kinematics(mirrored),
    )
    reflection = torch.diag(torch.tensor([-1.0, 1.0, 1.0], dtype=torch.float64))
    twins = list(MIRRORED_JOINTS)
    torch.testing.assert_close(mirrored_joints, joints[:, twins] @ reflection)
    torch.testing.assert_close(mirrored_rotations, reflection @ rotations[:, twins] @ reflection)


def test_labels_and_texts_swap_hands_and_other_extras_are_kept(random_motion):
    motion = _labelled(random_motion)
    mirrored = mirror_motion(motion)
    labels = motion.extras["gesture_labels"]
    np.testing.assert_array_equal(mirrored.extras["gesture_labels"], labels[:, ::-1])
    assert mirrored.extras["mocap_framerate"] == 120.0
    assert mirrored.texts == {"hand": ["The right hand waves; the Left hand stays still."]}
    assert mirrored.source.endswith("(mirrored)")


def test_a_left_fist_and_right_point_become_a_left_point_and_right_fist(random_motion):
    def hand(shape, side):
        return coordinates_to_axis_angle(KEY_COORDINATES[key_index(shape)], side)

    pose = np.concatenate((hand("fist", "left"), hand("point", "right")))
    motion = replace(random_motion(3), hand_pose=np.repeat(pose[None], 3, axis=0))
    mirrored = mirror_motion(motion)
    left = classify_gestures(mirrored.hand_pose[:, :15], side="left")
    right = classify_gestures(mirrored.hand_pose[:, 15:], side="right")
    assert [GESTURE_NAMES[k] for k in (*left, *right)] == ["point"] * 3 + ["fist"] * 3


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("the left hand", "the right hand"),
        ("Left and RIGHT", "Right and LEFT"),
        ("turns clockwise, then counter-clockwise", "turns counterclockwise, then clockwise"),
        ("anticlockwise; counterclockwise", "clockwise; clockwise"),
        ("Counter clockwise, anti-clockwise", "Clockwise, clockwise"),
        (
            "leftwards, Rightmost, left_hand, lefthand",
            "rightwards, Leftmost, right_hand, righthand",
        ),
        ("leftover rights stay", "leftover rights stay"),
        ("", ""),
    ],
)
def test_mirror_text_swaps_whole_words_and_keeps_case(text, expected):
    assert mirror_text(text) == expected
