"""Gesture accuracy against the shapes a clip's text requests (synthetic benchmark only).

A hand's description names a static shape it must end up holding when its program is ``hold``
(not the idle relaxed hand, which a text may leave unnamed) or ``transition`` (its target
``shape_b``). The frames where the ground-truth hand holds that shape are read from the clip's
``gesture_labels``; a generated hand counts as correct when the gesture classifier's majority
label over those frames is the requested shape. Each hand is scored on its own.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from both2hands.evaluation.gestures import HAND_SIDES, classify_gestures
from both2hands.motion import Motion
from both2hands.motion.synthetic.shapes import NUM_GESTURES, NUM_HAND_JOINTS_ONE, key_index

__all__ = [
    "ShapeRequest",
    "requested_shape",
    "requested_shape_accuracy",
    "requested_shape_labels",
    "shape_requests",
]

_TARGET = {"hold": "shape_a", "transition": "shape_b"}


@dataclass(frozen=True)
class ShapeRequest:
    """A static shape one hand of one clip is asked for, and the frames it is held there."""

    clip: int
    """Position of the clip in the evaluated list."""
    hand: int
    """0 = left, 1 = right."""
    shape: int
    """Index into ``GESTURE_NAMES``."""
    frames: np.ndarray
    """``(frames,)`` bool: where the ground-truth hand is labelled with ``shape``."""


def requested_shape(program: dict[str, Any]) -> str | None:
    """Return the static shape a synthetic hand program asks for: a hold's shape or a
    transition's target, None for a movement or for staying relaxed (which texts may leave
    unnamed)."""
    if program["kind"] not in _TARGET or (
        program["kind"] == "hold" and program["shape_a"] == "relaxed"
    ):
        return None
    return program[_TARGET[program["kind"]]]


def shape_requests(
    records: Sequence[dict[str, Any]], clips: Sequence[Motion]
) -> list[ShapeRequest]:
    """Return the shape requests of clips given their synthetic records (``{split}.json``).

    ``records[k]`` must be the record of ``clips[k]`` (its ``spec`` holds the hand programs);
    requests whose shape is never reached in the ground truth are left out.
    """
    requests = []
    for position, (record, clip) in enumerate(zip(records, clips, strict=True)):
        labels = clip.extras["gesture_labels"]
        for hand, side in enumerate(HAND_SIDES):
            target = requested_shape(record["spec"][side])
            if target is None:
                continue
            shape = key_index(target)
            frames = labels[:, hand] == shape
            if frames.any():
                requests.append(ShapeRequest(position, hand, shape, frames))
    return requests


def requested_shape_labels(
    hand_poses: Sequence[np.ndarray], requests: Sequence[ShapeRequest]
) -> np.ndarray:
    """Return, per request, the classifier's most frequent label over the request's frames.

    ``hand_poses[k]`` is clip ``k``'s axis-angle hands ``(frames, 30, 3)``.
    """
    labels = []
    for request in requests:
        joints = slice(request.hand * NUM_HAND_JOINTS_ONE, (request.hand + 1) * NUM_HAND_JOINTS_ONE)
        hand = hand_poses[request.clip][request.frames][:, joints]
        frame_labels = classify_gestures(hand, side=HAND_SIDES[request.hand])
        labels.append(np.bincount(frame_labels, minlength=NUM_GESTURES).argmax())
    return np.asarray(labels, dtype=np.int64)


def requested_shape_accuracy(
    hand_poses: Sequence[np.ndarray], requests: Sequence[ShapeRequest]
) -> float:
    """Return the fraction of requests whose generated hand holds the requested shape.

    ``hand_poses[k]`` is clip ``k``'s axis-angle hands ``(frames, 30, 3)``; a request is met when
    the classifier's most frequent label over the request's frames is the requested shape.
    """
    if not requests:
        raise ValueError("requested_shape_accuracy: no shape requests to score.")
    labels = requested_shape_labels(hand_poses, requests)
    return float(np.mean(labels == np.array([request.shape for request in requests])))
