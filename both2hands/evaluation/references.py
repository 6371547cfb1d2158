"""Reference hands: what the metrics give hands that ignore the body, the text or time.

Each builder returns, per clip, axis-angle hands ``(frames, 30, 3)`` float64 (SMPL-H joints
22–51, left hand then right), one array per clip in the clips' order, to be scored like any
generated row:

- ``static_template_hands``: each hand holds the key pose its text requests on every frame
  (``shape_requests.requested_shape``; ``relaxed`` where nothing is requested). It answers every
  gesture request exactly and never moves.
- ``snapped_hands``: the ground truth snapped frame by frame to the key pose of its gesture label
  (``gestures.classify_gestures``): the right shapes at the right times, with none of the motion
  between them and a jump at every change of label.
- ``restyled_hands``: each clip's hand programs (shapes, timing, movements) rendered again with
  a freshly drawn hand style (``sample_hand_style``: the tremor, the pull towards another shape,
  the finger lag), which no text or body tells: what a generator that makes exactly the
  requested motion and draws its style as the data does would score. Not an upper bound: one
  that always uses a moderate tremor is nearer more clips' jerk (``docs/evaluation.md``).
- ``constant_shape_hands``: every hand one key pose on every frame (``most_common_requested_shape``
  of the train split gives the majority-class baseline of gesture accuracy).
- ``mean_pose_hands``: every frame one mean pose (``mean_hand_pose`` of the train split): what a
  body- and text-blind regressor converges to.

Key poses are the synthetic generator's own (``both2hands.motion.synthetic.shapes``), so these
rows are defined on the synthetic benchmark only.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from both2hands.evaluation.gestures import HAND_SIDES, classify_gestures
from both2hands.evaluation.shape_requests import requested_shape
from both2hands.geometry import NUM_HAND_JOINTS
from both2hands.motion import Motion
from both2hands.motion.synthetic.coupling import sample_hand_style
from both2hands.motion.synthetic.generator import frame_clock, render_hand_pose
from both2hands.motion.synthetic.programs import HandProgram
from both2hands.motion.synthetic.shapes import (
    GESTURE_NAMES,
    KEY_COORDINATES,
    KEY_NAMES,
    coordinates_to_axis_angle,
    key_index,
)

__all__ = [
    "constant_shape_hands",
    "mean_hand_pose",
    "mean_pose_hands",
    "most_common_requested_shape",
    "restyled_hands",
    "snapped_hands",
    "static_template_hands",
]

_UNREQUESTED = "relaxed"
"""What a hand holds when its text requests no static shape."""


def _key_pose(name: str, side: str) -> np.ndarray:
    """Return one hand's axis-angle ``(15, 3)`` of the key pose ``name``."""
    return coordinates_to_axis_angle(KEY_COORDINATES[key_index(name)], side)


def _hold(clip: Motion, left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """Return ``(frames, 30, 3)`` hands holding ``left`` and ``right`` ``(15, 3)`` on every frame."""
    both = np.concatenate((left, right))[None]
    return np.repeat(both, clip.num_frames, axis=0).astype(np.float64)


def static_template_hands(
    records: Sequence[dict[str, Any]], clips: Sequence[Motion]
) -> list[np.ndarray]:
    """Return hands that hold the requested key pose of each hand on every frame of its clip.

    ``records[k]`` is the synthetic record of ``clips[k]`` (``read_split(...).records``); a hand
    whose program requests no static shape holds ``relaxed``.
    """
    if len(records) != len(clips):
        raise ValueError(f"{len(records)} records for {len(clips)} clips.")
    hands = []
    for record, clip in zip(records, clips, strict=True):
        poses = [
            _key_pose(requested_shape(record["spec"][side]) or _UNREQUESTED, side)
            for side in HAND_SIDES
        ]
        hands.append(_hold(clip, *poses))
    return hands


def snapped_hands(clips: Sequence[Motion]) -> list[np.ndarray]:
    """Return each clip's ground-truth hands replaced, frame by frame, by the key pose of the
    gesture classifier's label of that frame."""
    table = {
        side: np.stack([_key_pose(name, side) for name in GESTURE_NAMES]) for side in HAND_SIDES
    }
    hands = []
    for clip in clips:
        labels = classify_gestures(clip.hand_pose)  # (frames, 2)
        hands.append(
            np.concatenate(
                [table[side][labels[:, hand]] for hand, side in enumerate(HAND_SIDES)], axis=1
            ).astype(np.float64)
        )
    return hands


def restyled_hands(
    records: Sequence[dict[str, Any]], fps: float, seed: int | None = 0
) -> list[np.ndarray]:
    """Return each record's hands rendered from its own programs at ``fps``, every hand with a new
    style drawn from ``seed`` (the generator's own distribution); ``seed=None`` keeps each
    record's style, which gives back the stored ground truth.

    ``records`` are synthetic records (``read_split(...).records``); the clips' lengths are theirs.
    """
    rng = np.random.default_rng(seed)
    lengths = [record["frames"] for record in records]
    programs = {side: [] for side in HAND_SIDES}
    for record in records:
        for side in HAND_SIDES:
            program = HandProgram.from_dict(record["spec"][side])
            if seed is not None:
                program = replace(program, style=sample_hand_style(rng))
            programs[side].append(program)
    hand_pose = render_hand_pose(programs, lengths, fps)
    offsets = frame_clock(lengths, fps)[0]
    return [hand_pose[offsets[k] : offsets[k + 1]] for k in range(len(records))]


def constant_shape_hands(clips: Sequence[Motion], shape: str) -> list[np.ndarray]:
    """Return hands holding the key pose ``shape`` (a name of ``KEY_NAMES``) on every frame."""
    if shape not in KEY_NAMES:
        raise ValueError(f"Unknown hand shape {shape!r}; expected one of {', '.join(KEY_NAMES)}.")
    left, right = (_key_pose(shape, side) for side in HAND_SIDES)
    return [_hold(clip, left, right) for clip in clips]


def mean_pose_hands(clips: Sequence[Motion], mean: np.ndarray) -> list[np.ndarray]:
    """Return hands holding ``mean`` (axis-angle ``(30, 3)`` or ``(90,)``) on every frame."""
    mean = np.asarray(mean, dtype=np.float64)
    if mean.size != NUM_HAND_JOINTS * 3:
        raise ValueError(f"mean must be a (30, 3) hand pose, got shape {mean.shape}.")
    mean = mean.reshape(NUM_HAND_JOINTS, 3)
    return [np.repeat(mean[None], clip.num_frames, axis=0) for clip in clips]


def most_common_requested_shape(records: Sequence[dict[str, Any]]) -> str:
    """Return the static shape that the hand programs of ``records`` request most often.

    Both hands of every record count (``requested_shape``); ties go to the earlier name of
    ``GESTURE_NAMES``. On the train split this is the majority class of gesture accuracy.
    """
    counts = Counter(
        shape
        for record in records
        for side in HAND_SIDES
        if (shape := requested_shape(record["spec"][side])) is not None
    )
    if not counts:
        raise ValueError("most_common_requested_shape: no hand program requests a static shape.")
    order = {name: index for index, name in enumerate(KEY_NAMES)}
    return min(counts, key=lambda name: (-counts[name], order[name]))


def mean_hand_pose(hand_poses: Sequence[np.ndarray] | np.ndarray) -> np.ndarray:
    """Return the mean axis-angle hand pose ``(30, 3)`` float64 over every frame of ``hand_poses``.

    ``hand_poses`` is one array of frames ``(frames, 30, 3)`` or a list of clips' arrays. The
    mean is taken on the rotation vectors, as a pose-space mean (MANO's ``hands_mean``).
    """
    if not isinstance(hand_poses, np.ndarray):
        hand_poses = np.concatenate([np.asarray(pose) for pose in hand_poses])
    frames = np.asarray(hand_poses, dtype=np.float64).reshape(-1, NUM_HAND_JOINTS, 3)
    if frames.shape[0] == 0:
        raise ValueError("mean_hand_pose needs at least one frame.")
    return frames.mean(axis=0)
