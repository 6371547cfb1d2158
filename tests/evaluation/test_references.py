"""The reference rows' hands: static template, snapped, restyled, one constant shape, the mean
pose."""

from __future__ import annotations

import numpy as np
import pytest

from both2hands.evaluation import classify_gestures, requested_shape_accuracy, shape_requests
from both2hands.evaluation.references import (
    constant_shape_hands,
    mean_hand_pose,
    mean_pose_hands,
    most_common_requested_shape,
    restyled_hands,
    snapped_hands,
    static_template_hands,
)
from both2hands.evaluation.shape_requests import requested_shape
from both2hands.motion.synthetic.shapes import GESTURE_NAMES, key_index
from both2hands.motion.synthetic.store import read_split


@pytest.fixture(scope="module")
def split(tiny_dataset):
    data = read_split(tiny_dataset, "test")
    clips = [data.clip(k, f"test#{k}") for k in range(len(data.records))]
    return data.records, clips


def _check_layout(hands: list[np.ndarray], clips) -> None:
    assert len(hands) == len(clips)
    for pose, clip in zip(hands, clips, strict=True):
        assert pose.shape == (clip.num_frames, 30, 3) and pose.dtype == np.float64


def test_static_template_holds_the_requested_shape_on_every_frame(split) -> None:
    records, clips = split
    hands = static_template_hands(records, clips)
    _check_layout(hands, clips)
    requested = 0
    for record, pose in zip(records, hands, strict=True):
        np.testing.assert_array_equal(pose, np.repeat(pose[:1], len(pose), axis=0))  # still
        labels = classify_gestures(pose)  # (frames, 2)
        for hand, side in enumerate(("left", "right")):
            shape = requested_shape(record["spec"][side])
            requested += shape is not None
            np.testing.assert_array_equal(labels[:, hand], key_index(shape or "relaxed"))
    assert requested >= 10
    assert requested_shape_accuracy(hands, shape_requests(records, clips)) == 1.0
    with pytest.raises(ValueError, match="records for"):
        static_template_hands(records[:-1], clips)


def test_snapped_hands_are_the_key_poses_of_the_ground_truth_labels(split) -> None:
    _, clips = split
    hands = snapped_hands(clips)
    _check_layout(hands, clips)
    for clip, pose in zip(clips, hands, strict=True):
        truth_labels = classify_gestures(clip.hand_pose)
        np.testing.assert_array_equal(classify_gestures(pose), truth_labels)
        first = constant_shape_hands([clip.slice(0, 1)], GESTURE_NAMES[truth_labels[0, 0]])[0]
        np.testing.assert_allclose(pose[0, :15], first[0, :15])  # the key pose itself
    changes = sum(int((np.diff(classify_gestures(c.hand_pose), axis=0) != 0).any()) for c in clips)
    assert changes > 0  # some clips change shape, so the snapped hands jump


def test_restyled_hands_are_the_programs_with_another_style(tiny_dataset) -> None:
    data = read_split(tiny_dataset, "test")
    records = data.records
    clips = [data.clip(k, f"test#{k}") for k in range(len(records))]
    own = restyled_hands(records, data.fps, seed=None)  # each record's own style
    _check_layout(own, clips)
    for pose, clip in zip(own, clips, strict=True):
        np.testing.assert_allclose(pose, clip.hand_pose, atol=1e-6)  # the ground truth, re-made
    hands = restyled_hands(records, data.fps, seed=0)
    _check_layout(hands, clips)
    for pose, again in zip(hands, restyled_hands(records, data.fps, seed=0), strict=True):
        np.testing.assert_array_equal(pose, again)  # a seed gives one draw
    moved = [np.abs(pose - clip.hand_pose).max() for pose, clip in zip(hands, clips, strict=True)]
    assert min(moved) > 1e-3  # every clip's hands are another draw ...
    assert requested_shape_accuracy(hands, shape_requests(records, clips)) >= 0.95  # ... of it


def test_constant_shape_and_mean_pose_hands_hold_one_pose(split) -> None:
    _, clips = split
    fists = constant_shape_hands(clips, "fist")
    _check_layout(fists, clips)
    assert all((classify_gestures(pose) == key_index("fist")).all() for pose in fists)
    with pytest.raises(ValueError, match="Unknown hand shape 'wave'"):
        constant_shape_hands(clips, "wave")
    mean = np.random.default_rng(0).normal(size=(30, 3))
    held = mean_pose_hands(clips, mean.reshape(90))
    _check_layout(held, clips)
    for pose in held:
        np.testing.assert_array_equal(pose, np.broadcast_to(mean, pose.shape))
    with pytest.raises(ValueError, match=r"\(30, 3\) hand pose"):
        mean_pose_hands(clips, np.zeros(15))


def test_mean_hand_pose_is_the_mean_rotation_vector_over_frames() -> None:
    first = np.zeros((2, 30, 3))
    second = np.ones((1, 30, 3)) * 3
    np.testing.assert_allclose(mean_hand_pose([first, second]), np.ones((30, 3)))
    np.testing.assert_allclose(mean_hand_pose(np.concatenate([first, second])), np.ones((30, 3)))
    with pytest.raises(ValueError, match="at least one frame"):
        mean_hand_pose(np.zeros((0, 30, 3)))


def _record(left: dict, right: dict) -> dict:
    return {"spec": {"left": left, "right": right}}


def test_most_common_requested_shape_counts_both_hands_and_breaks_ties_by_name_order() -> None:
    fist = {"kind": "hold", "shape_a": "fist"}
    to_point = {"kind": "transition", "shape_a": "relaxed", "shape_b": "point"}
    relaxed = {"kind": "hold", "shape_a": "relaxed"}
    records = [_record(to_point, relaxed), _record(to_point, fist), _record(relaxed, relaxed)]
    assert most_common_requested_shape(records) == "point"  # 2 points, 1 fist, relaxed unnamed
    tied = [_record(to_point, fist)]
    assert most_common_requested_shape(tied) == "fist"  # fist comes before point
    with pytest.raises(ValueError, match="no hand program requests"):
        most_common_requested_shape([_record(relaxed, relaxed)])
