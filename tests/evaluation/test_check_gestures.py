"""scripts/check_gestures.py's breakdowns of the gate, on hand-made requests and labels."""

from __future__ import annotations

import numpy as np

from both2hands.evaluation import GESTURE_NAMES
from both2hands.evaluation.shape_requests import ShapeRequest


def _request(clip: int, hand: int, shape: str) -> ShapeRequest:
    return ShapeRequest(clip, hand, GESTURE_NAMES.index(shape), np.ones(3, dtype=bool))


def test_breakdowns_group_requests_by_what_the_other_hand_is_asked(load_script) -> None:
    script = load_script("check_gestures")
    records = [
        {"spec": {"left": {"kind": "hold", "shape_a": "fist"}, "right": {"kind": "hold", "shape_a": "fist"}}},
        {"spec": {"left": {"kind": "hold", "shape_a": "relaxed"}, "right": {"kind": "transition", "shape_a": "fist", "shape_b": "point"}}},
        {"spec": {"left": {"kind": "wave"}, "right": {"kind": "transition", "shape_a": "fist", "shape_b": "v_sign"}}},
        {"spec": {"left": {"kind": "transition", "shape_a": "fist", "shape_b": "point"}, "right": {"kind": "hold", "shape_a": "fist"}}},
    ]  # fmt: skip
    requests = [
        _request(0, 0, "fist"), _request(0, 1, "fist"),  # both hands: the same shape
        _request(1, 1, "point"),  # the other hand stays relaxed (and is not a request)
        _request(2, 1, "v_sign"),  # the other hand waves
        _request(3, 0, "point"), _request(3, 1, "fist"),  # different shapes
    ]  # fmt: skip
    got = ["fist", "relaxed", "relaxed", "relaxed", "fist", "fist"]
    labels = np.array([GESTURE_NAMES.index(name) for name in got])
    assert script._by_other_hand(records, requests, labels) == (
        "hold to another shape 0/1 (0 relaxed); movement 0/1 (1 relaxed); "
        "relaxed 0/1 (1 relaxed); same shape 1/2 (1 relaxed); "
        "transition to another shape 1/1 (0 relaxed)"
    )
    assert script._breakdown(labels, requests) == (
        "symmetric 1/2; asymmetric 1/4; misses: relaxed 3, other hand's shape 1, other 0"
    )
    assert script._by_shape(requests, labels) == (
        "fist 2/3 (misses: relaxed 1); point 0/2 (misses: fist 1, relaxed 1); "
        "v_sign 0/1 (misses: relaxed 1)"
    )
