"""The motion features the evaluator networks read, computed from ``Motion`` records.

- Retrieval features ``(frames, 30, 9)``: every hand joint's global position and 6D rotation
  expressed in its own wrist's frame, ``R_w^T (p - p_w)`` and ``R_w^T R``. They are the global
  hand features ``X_B`` with the arm's motion factored out, so they describe what the fingers do
  (which the hand texts talk about), not where the body carries the hand.
- Autoencoder features ``(frames, 2, 135)``: each hand's local features ``x_T`` (15 joints × 9),
  the single-hand input of the bilateral paper's hand autoencoder.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from einops import rearrange

from both2hands.geometry import (
    LEFT_WRIST,
    RIGHT_WRIST,
    MotionFeatures,
    Skeleton,
    axis_angle_to_matrix,
    matrix_to_rot6d,
    motion_features,
    rot6d_to_matrix,
)
from both2hands.motion import Motion

__all__ = [
    "ClipFeatures",
    "clip_features",
    "clips_features",
    "motions_features",
    "pad_sequences",
    "wrist_relative_hands",
]

_FRAMES_PER_CALL = 4096
"""Frames of several motions put through one FK call: enough that FK's fixed cost per call (a
few dozen small tensor operations per tree level) no longer counts, few enough that each float32
intermediate stays under 8 MB (the fastest of 1,024–16,384 frames on the 2-core CPU)."""


def wrist_relative_hands(body_global: torch.Tensor, hands_global: torch.Tensor) -> torch.Tensor:
    """Return hand features ``(..., 30, 9)`` in each hand's wrist frame.

    Args:
        body_global: ``C_B`` ``(..., 22, 9)``; joints 20 and 21 are the left and right wrists.
        hands_global: ``X_B`` ``(..., 30, 9)``, left hand 15 joints then right hand 15.
    """
    wrists = body_global[..., [LEFT_WRIST, RIGHT_WRIST], :]  # (..., 2, 9)
    wrist_rotation = rot6d_to_matrix(wrists[..., 3:])[..., :, None, :, :]  # (..., 2, 1, 3, 3)
    hands = rearrange(hands_global, "... (hand joint) f -> ... hand joint f", hand=2)
    offset = (hands[..., :3] - wrists[..., None, :3])[..., None]
    positions = (wrist_rotation.transpose(-1, -2) @ offset)[..., 0]
    rotations = wrist_rotation.transpose(-1, -2) @ rot6d_to_matrix(hands[..., 3:])
    relative = torch.cat((positions, matrix_to_rot6d(rotations)), dim=-1)
    return rearrange(relative, "... hand joint f -> ... (hand joint) f")


@dataclass(frozen=True)
class ClipFeatures:
    """The two evaluator inputs of one motion (float32)."""

    retrieval: torch.Tensor
    """Wrist-relative hands ``(frames, 30, 9)`` (see ``wrist_relative_hands``)."""
    hands_local: torch.Tensor
    """Each hand's local features ``x_T`` ``(frames, 2, 135)``, left then right."""


def _evaluator_inputs(features: MotionFeatures) -> ClipFeatures:
    return ClipFeatures(
        retrieval=wrist_relative_hands(features.body_global, features.hands_global),
        hands_local=rearrange(features.hands_local, "t (hand joint) f -> t hand (joint f)", hand=2),
    )


def clip_features(motion: Motion, skeleton: Skeleton) -> ClipFeatures:
    """Return the retrieval and autoencoder features of a motion on ``skeleton`` (one FK pass)."""
    return _evaluator_inputs(motion.features(skeleton))


def clips_features(motions: Sequence[Motion], skeleton: Skeleton) -> list[ClipFeatures]:
    """Return ``clip_features`` of each motion, with FK run on many motions' frames at once."""
    return [_evaluator_inputs(features) for features in motions_features(motions, skeleton)]


def motions_features(motions: Sequence[Motion], skeleton: Skeleton) -> list[MotionFeatures]:
    """Return ``Motion.features(skeleton)`` (float32) of each motion, computed many at once."""
    result = []
    for lengths, features in _grouped_features(motions, skeleton):
        result += [
            MotionFeatures(*parts)
            for parts in zip(
                features.body_global.split(lengths),
                features.hands_global.split(lengths),
                features.hands_local.split(lengths),
                strict=True,
            )
        ]
    return result


def _grouped_features(
    motions: Sequence[Motion], skeleton: Skeleton
) -> Iterator[tuple[list[int], MotionFeatures]]:
    """Yield the frame counts of consecutive motions and the features of their frames, joined.

    Every feature of a frame depends on that frame alone, so the frames of consecutive motions
    go through FK together: the same values as one call per motion, without paying the fixed
    cost of each call once per clip.
    """
    for group in _consecutive_groups([m.num_frames for m in motions], _FRAMES_PER_CALL):
        chunk = motions[group]
        rotations = axis_angle_to_matrix(
            torch.as_tensor(np.concatenate([m.axis_angles() for m in chunk]), dtype=torch.float32)
        )
        translation = torch.as_tensor(
            np.concatenate([m.root_translation for m in chunk]), dtype=torch.float32
        )
        yield [m.num_frames for m in chunk], motion_features(rotations, skeleton, translation)


def _consecutive_groups(sizes: Sequence[int], limit: int) -> Iterator[slice]:
    """Yield slices of consecutive items whose sizes sum to at most ``limit`` (one item if larger)."""
    first = 0
    while first < len(sizes):
        stop, total = first + 1, sizes[first]
        while stop < len(sizes) and total + sizes[stop] <= limit:
            total += sizes[stop]
            stop += 1
        yield slice(first, stop)
        first = stop


def pad_sequences(sequences: Sequence[torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
    """Return sequences ``(frames_i, ...)`` zero-padded to ``(batch, frames, ...)``, and the mask.

    The mask ``(batch, frames)`` is True at padding frames.
    """
    frames = max(sequence.shape[0] for sequence in sequences)
    batch = sequences[0].new_zeros(len(sequences), frames, *sequences[0].shape[1:])
    padding = torch.ones(len(sequences), frames, dtype=torch.bool)
    for row, sequence in enumerate(sequences):
        batch[row, : sequence.shape[0]] = sequence
        padding[row, : sequence.shape[0]] = False
    return batch, padding
