"""Left–right mirroring of a motion and its description (training augmentation).

Mirroring reflects the whole motion across the body's sagittal (Y–Z) plane: every joint trades
places with its left/right twin, every rotation vector ``(x, y, z)`` becomes ``(x, -y, -z)`` and the
root moves to ``-x``. The description follows: ``left`` and ``right`` trade places, and so do
``clockwise`` and ``counterclockwise``. HumanML3D doubles its training set this way; here it also
shows the text denoiser every sentence with its hands swapped, which is what it has to learn to
bind a shape to the hand the text names.

The synthetic hand shapes are defined for the left hand and mirrored the same way for the right
(``both2hands.motion.synthetic.shapes``), so a mirrored clip's left hand holds exactly the shape its
right hand held, and the gesture classifier labels it so.
"""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np

from both2hands.geometry import JOINT_NAMES, Skeleton
from both2hands.motion.motion import Motion

__all__ = ["MIRRORED_JOINTS", "mirror_motion", "mirror_text"]

ROTATION_MIRROR = np.array([1.0, -1.0, -1.0])
"""A rotation vector's reflection across the Y–Z plane."""


def _twin(name: str) -> str:
    for a, b in (("left_", "right_"), ("right_", "left_")):
        if name.startswith(a):
            return b + name[len(a) :]
    return name


MIRRORED_JOINTS: tuple[int, ...] = tuple(JOINT_NAMES.index(_twin(name)) for name in JOINT_NAMES)
"""For each SMPL-H joint, the index of its left/right twin (itself on the mid-line)."""

# Whole words, longest spellings first so that "counter clockwise" is one word here.
_WORDS = re.compile(
    r"\b(?:(?P<anti>(?:counter|anti)[\s-]?clockwise)|(?P<clockwise>clockwise)"
    r"|(?P<side>left|right)(?P<suffix>wards?|most|hand|_hand)?)\b",
    re.IGNORECASE,
)


def _same_case(word: str, like: str) -> str:
    if like.isupper() and len(like) > 1:
        return word.upper()
    if like[0].isupper():
        return word[0].upper() + word[1:]
    return word


def _swap(match: re.Match[str]) -> str:
    if match["anti"]:
        return _same_case("clockwise", match["anti"])
    if match["clockwise"]:
        return _same_case("counterclockwise", match["clockwise"])
    side = "right" if match["side"].lower() == "left" else "left"
    return _same_case(side, match["side"]) + (match["suffix"] or "")


def mirror_text(text: str) -> str:
    """Return ``text`` with ``left``/``right`` and clockwise/counterclockwise swapped.

    Whole words only, case kept: ``"The Left hand"`` → ``"The Right hand"``, ``"leftwards"`` →
    ``"rightwards"`` (also ``-most``, ``-hand``); ``"leftover"`` is left alone. Every spelling of
    counterclockwise (``counter-clockwise``, ``anticlockwise``, ...) becomes ``clockwise``, and
    ``clockwise`` becomes ``counterclockwise``.
    """
    return _WORDS.sub(_swap, text)


def mirror_motion(motion: Motion, skeleton: Skeleton | None = None) -> Motion:
    """Return ``motion`` reflected left–right, with its texts and gesture labels to match.

    Args:
        motion: the clip.
        skeleton: its rest skeleton; only the pelvis's rest ``x`` is used, so that the pelvis
            (``trans`` plus that rest position) lands at ``-x`` (default: ``Skeleton.default()``,
            whose pelvis is on the mid-line).

    ``extras["gesture_labels"]`` ``(frames, 2)`` (left, right) has its columns swapped; other
    extras are kept unchanged. Mirroring twice gives the clip back (its texts too, unless they
    spell counterclockwise otherwise than ``counterclockwise``).
    """
    skeleton = skeleton if skeleton is not None else Skeleton.default()
    pelvis_x = float(skeleton.offsets[0, 0])
    rotations = motion.axis_angles()[:, list(MIRRORED_JOINTS)] * ROTATION_MIRROR
    translation = motion.root_translation * np.array([-1.0, 1.0, 1.0])
    translation[:, 0] -= 2.0 * pelvis_x
    extras = dict(motion.extras)
    if "gesture_labels" in extras:
        extras["gesture_labels"] = np.asarray(extras["gesture_labels"])[:, ::-1].copy()
    frames = motion.num_frames
    return replace(
        motion,
        root_translation=translation,
        root_orient=rotations[:, 0].copy(),
        body_pose=rotations[:, 1:22].copy(),
        hand_pose=rotations[:, 22:].copy().reshape(frames, 30, 3),
        texts={kind: [mirror_text(text) for text in texts] for kind, texts in motion.texts.items()},
        extras=extras,
        source=f"{motion.source} (mirrored)",
    )
