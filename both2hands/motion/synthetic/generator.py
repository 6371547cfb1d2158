"""Rendering of clip specifications into SMPL-H pose arrays, all clips and frames at once."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from both2hands.motion.synthetic.body import render_body
from both2hands.motion.synthetic.coupling import ClipSpec
from both2hands.motion.synthetic.programs import HandFrames, HandProgram, render_hands
from both2hands.motion.synthetic.shapes import coordinates_to_axis_angle

__all__ = ["HAND_SIDES", "ClipBatch", "frame_clock", "render_clips", "render_hand_pose"]

HAND_SIDES = ("left", "right")  # SMPL-H order of the hands in hand_pose and gesture_labels


@dataclass(frozen=True)
class ClipBatch:
    """Clips rendered with their frames concatenated; clip ``i`` is ``offsets[i]:offsets[i + 1]``.

    Attributes:
        offsets: ``(clips + 1,)`` int64 frame offsets.
        root_translation: ``(frames, 3)``.
        root_orient: ``(frames, 3)`` axis-angle.
        body_pose: ``(frames, 21, 3)`` axis-angle, joints 1–21.
        hand_pose: ``(frames, 30, 3)`` axis-angle, left hand 15 then right hand 15.
        gesture_labels: ``(frames, 2)`` int8, the gesture each hand (left, right) holds, or -1.
    """

    offsets: np.ndarray
    root_translation: np.ndarray
    root_orient: np.ndarray
    body_pose: np.ndarray
    hand_pose: np.ndarray
    gesture_labels: np.ndarray


def frame_clock(lengths: Sequence[int], fps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return ``(offsets, clip, time)`` of clips of ``lengths`` frames concatenated at ``fps``:
    ``(clips + 1,)`` frame offsets, and per frame its clip and its seconds since the clip's start."""
    lengths = np.asarray(lengths, dtype=np.int64)
    offsets = np.concatenate(([0], np.cumsum(lengths)))
    clip = np.repeat(np.arange(len(lengths)), lengths)
    return offsets, clip, (np.arange(offsets[-1]) - offsets[clip]) / fps


def _hand_pose(hands: Sequence[HandFrames]) -> np.ndarray:
    """Return the axis-angle ``(frames, 30, 3)`` of the rendered left and right hands."""
    return np.concatenate(
        [
            coordinates_to_axis_angle(frames.coordinates, side)
            for frames, side in zip(hands, HAND_SIDES, strict=True)
        ],
        axis=1,
    )


def render_hand_pose(
    programs: dict[str, Sequence[HandProgram]], lengths: Sequence[int], fps: float
) -> np.ndarray:
    """Return the hands alone, axis-angle ``(frames, 30, 3)`` with the clips concatenated, of
    ``programs[side][k]`` for clip ``k`` of ``lengths[k]`` frames at ``fps``."""
    _, clip, time = frame_clock(lengths, fps)
    return _hand_pose([render_hands(programs[side], clip, time) for side in HAND_SIDES])


def render_clips(specs: Sequence[ClipSpec], fps: float) -> ClipBatch:
    """Return the clips of ``specs`` rendered at ``fps`` frames per second (float64 poses)."""
    offsets, clip, time = frame_clock([spec.frames for spec in specs], fps)
    body = render_body([spec.body for spec in specs], clip, time)
    hands = [render_hands([spec.hand(side) for spec in specs], clip, time) for side in HAND_SIDES]
    hand_pose = _hand_pose(hands)
    return ClipBatch(
        offsets=offsets,
        root_translation=body.root_translation,
        root_orient=body.root_orient,
        body_pose=body.body_pose,
        hand_pose=hand_pose,
        gesture_labels=np.stack([frames.labels for frames in hands], axis=1).astype(np.int8),
    )
