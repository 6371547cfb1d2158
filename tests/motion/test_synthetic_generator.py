"""Rendered synthetic clips: finite, in range, left/right independent, coupled to the body."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from both2hands.evaluation import classify_gestures
from both2hands.geometry import PARENTS, Skeleton, axis_angle_to_matrix, forward_kinematics
from both2hands.motion.synthetic.body import BodyProgram
from both2hands.motion.synthetic.coupling import ClipSpec, sample_clip
from both2hands.motion.synthetic.generator import ClipBatch, render_clips
from both2hands.motion.synthetic.programs import HandProgram
from both2hands.motion.synthetic.shapes import (
    ANATOMICAL_RANGES,
    COUNT_CHAIN,
    FLEX,
    GESTURE_NAMES,
    THUMB,
    axis_angle_to_coordinates,
)
from both2hands.motion.synthetic.text import describe_clip

FPS = 30.0
FRAMES = 150
HAND = {"left": slice(0, 15), "right": slice(15, 30)}
SIDE_INDEX = {"left": 0, "right": 1}
WRIST = {"left": 20, "right": 21}
SHOULDER = {"left": 16, "right": 17}
CHEST = 9  # spine3


@pytest.fixture(scope="module")
def sampled() -> tuple[list[ClipSpec], ClipBatch]:
    """Return 400 sampled 150-frame clips and their rendering."""
    rng = np.random.default_rng(7)
    specs = [sample_clip(rng, FRAMES, FPS) for _ in range(400)]
    return specs, render_clips(specs, FPS)


def _clip(batch: ClipBatch, index: int, name: str) -> np.ndarray:
    return getattr(batch, name)[batch.offsets[index] : batch.offsets[index + 1]]


def _coordinates(batch: ClipBatch, index: int, side: str) -> np.ndarray:
    return axis_angle_to_coordinates(_clip(batch, index, "hand_pose")[:, HAND[side]], side)


def _closure(coordinates: np.ndarray) -> np.ndarray:
    """Return how closed the four long fingers are: mean MCP + PIP flexion per frame."""
    fingers = coordinates[:, : THUMB * 3].reshape(len(coordinates), THUMB, 3, 3)
    return fingers[:, :, :2, FLEX].sum(-1).mean(-1)


def _forward_kinematics(batch: ClipBatch, index: int) -> tuple[np.ndarray, np.ndarray]:
    """Return global joint rotations ``(frames, 52, 3, 3)`` and positions ``(frames, 52, 3)``."""
    axis_angle = np.concatenate(
        (
            _clip(batch, index, "root_orient")[:, None],
            _clip(batch, index, "body_pose"),
            _clip(batch, index, "hand_pose"),
        ),
        axis=1,
    )
    translation = torch.from_numpy(_clip(batch, index, "root_translation"))
    skeleton = Skeleton.default()
    rotations, positions = forward_kinematics(
        axis_angle_to_matrix(torch.from_numpy(axis_angle)), skeleton.offsets, PARENTS, translation
    )
    return rotations.numpy(), positions.numpy()


def _moving_side(spec: ClipSpec) -> list[str]:
    return [side for side in ("left", "right") if spec.body.moves(side)]


def test_clips_are_finite_and_shaped_like_motion_records(sampled) -> None:
    specs, batch = sampled
    frames = len(specs) * FRAMES
    assert batch.offsets[-1] == frames
    assert batch.body_pose.shape == (frames, 21, 3) and batch.hand_pose.shape == (frames, 30, 3)
    for name in ("root_translation", "root_orient", "body_pose", "hand_pose"):
        assert np.isfinite(getattr(batch, name)).all(), name
    assert np.abs(batch.root_translation).max() < 0.05  # the lower body stays near-still


def test_every_hand_joint_angle_is_inside_its_anatomical_range(sampled) -> None:
    _, batch = sampled
    for side in ("left", "right"):
        coordinates = axis_angle_to_coordinates(batch.hand_pose[:, HAND[side]], side)
        assert np.all(coordinates >= ANATOMICAL_RANGES[..., 0] - 1e-9), side
        assert np.all(coordinates <= ANATOMICAL_RANGES[..., 1] + 1e-9), side


def test_no_two_clips_are_identical(sampled) -> None:
    specs, batch = sampled
    first_frames = batch.hand_pose[batch.offsets[:-1]].reshape(len(specs), -1)
    assert len(np.unique(first_frames.round(6), axis=0)) == len(specs)


def test_gesture_labels_agree_with_the_classifier(sampled) -> None:
    _, batch = sampled
    labelled = batch.gesture_labels >= 0
    assert labelled.mean() > 0.5
    predicted = classify_gestures(batch.hand_pose)
    assert np.mean(predicted[labelled] == batch.gesture_labels[labelled]) > 0.995


def test_one_hand_does_not_depend_on_the_other_hands_program(sampled) -> None:
    specs, _ = sampled
    base = specs[:12]
    others = [
        HandProgram(kind="count_up", shape_a="fist", start=0.5, duration=2.5, repeats=5),
        HandProgram(kind="wiggle", start=0.2, duration=3.0, repeats=6),
    ]
    reference = render_clips(base, FPS)
    for other in others:
        for side, swapped in (("left", "right"), ("right", "left")):
            changed = render_clips([replace(s, **{swapped: other}) for s in base], FPS)
            np.testing.assert_array_equal(
                changed.hand_pose[:, HAND[side]], reference.hand_pose[:, HAND[side]]
            )
            assert not np.array_equal(
                changed.hand_pose[:, HAND[swapped]], reference.hand_pose[:, HAND[swapped]]
            )


def test_a_text_naming_only_one_hand_leaves_the_other_relaxed_and_still(sampled) -> None:
    specs, batch = sampled
    rng = np.random.default_rng(3)
    checked = 0
    for index, spec in enumerate(specs):
        for sentence in describe_clip(rng, spec, heldout=False).hand:
            named = [side for side in ("left", "right") if side in sentence.text]
            if len(named) != 1 or "both" in sentence.text:
                continue
            other = "right" if named == ["left"] else "left"
            coordinates = _coordinates(batch, index, other)
            labels = classify_gestures(_clip(batch, index, "hand_pose")[:, HAND[other]], side=other)
            assert np.all(labels == GESTURE_NAMES.index("relaxed")), sentence.text
            assert np.ptp(coordinates, axis=0).max() < np.radians(3.0), sentence.text
            checked += 1
    assert checked >= 20


def test_a_held_shape_is_the_shape_the_hand_shows_throughout(sampled) -> None:
    specs, batch = sampled
    held = [
        (i, side)
        for i, s in enumerate(specs)
        for side in ("left", "right")
        if s.hand(side).kind == "hold"
    ]
    assert len(held) >= 20
    for index, side in held:
        labels = classify_gestures(_clip(batch, index, "hand_pose")[:, HAND[side]], side=side)
        assert np.all(labels == GESTURE_NAMES.index(specs[index].hand(side).shape_a))


def test_fist_closure_follows_the_height_of_the_raised_arm(sampled) -> None:
    """Pearson correlation of wrist height (FK) and finger closure while the arm goes up.

    Frames after the arm starts coming down count only for open/close programs, which reopen
    then; a transition keeps its fist.
    """
    specs, batch = sampled
    correlations, reversed_correlations = [], []
    for index, spec in enumerate(specs):
        for side in _moving_side(spec):
            program = spec.hand(side)
            closes = program.kind == "open_close" or (
                program.kind == "transition" and program.shape_b == "fist"
            )
            if spec.body.kind not in ("raise_arm", "raise_both") or not (
                closes and program.coupled
            ):
                continue
            frames = (
                FRAMES
                if program.kind == "open_close" or not spec.body.returns
                else int(spec.body.release * FPS)
            )
            _, joints = _forward_kinematics(batch, index)
            height = (joints[:, WRIST[side], 1] - joints[:, SHOULDER[side], 1])[:frames]
            closure = _closure(_coordinates(batch, index, side))[:frames]
            correlations.append(np.corrcoef(height, closure)[0, 1])
            reversed_correlations.append(np.corrcoef(height, closure[::-1])[0, 1])
    assert len(correlations) >= 8
    assert np.median(correlations) > 0.95 and np.min(correlations) > 0.8
    assert np.median(reversed_correlations) < 0.5  # the measure does fail without the coupling


def test_the_index_extends_when_the_pointing_arm_is_extended(sampled) -> None:
    """The hand shows ``point`` within 0.3 s of the arm's full extension (in the chest's frame)."""
    specs, batch = sampled
    delays = []
    for index, spec in enumerate(specs):
        for side in _moving_side(spec):
            program = spec.hand(side)
            if spec.body.kind != "point" or not program.coupled or program.shape_b != "point":
                continue
            rotations, joints = _forward_kinematics(batch, index)
            arm = joints[:, WRIST[side]] - joints[:, SHOULDER[side]]
            reach = np.einsum("fji,fj->fi", rotations[:, CHEST], arm)[:, 2]  # forward, +Z
            extended = np.argmax(reach >= reach.min() + 0.99 * np.ptp(reach))
            labels = batch.gesture_labels[
                batch.offsets[index] : batch.offsets[index + 1], SIDE_INDEX[side]
            ]
            pointing = np.argmax(labels == GESTURE_NAMES.index("point"))
            delays.append((pointing - extended) / FPS)
    assert len(delays) >= 5
    # The last finger may lag the first by up to 0.2 s (style), so the full shape comes a bit later.
    assert np.min(delays) > -0.1 and np.max(delays) < 0.3


def test_body_programs_make_shapes_likely_but_never_certain() -> None:
    rng = np.random.default_rng(11)
    specs = [sample_clip(rng, FRAMES, FPS) for _ in range(3000)]

    def target_shapes(body_kind: str) -> list[str]:
        return [
            s.hand(side).shape_b
            for s in specs
            if s.body.kind == body_kind
            for side in _moving_side(s)
            if s.hand(side).coupled
        ]

    for body_kind, shape, low, high in (
        ("point", "point", 0.55, 0.85),
        ("clap", "flat_palm", 0.65, 0.95),
    ):
        shapes = target_shapes(body_kind)
        assert len(shapes) >= 100
        assert low < shapes.count(shape) / len(shapes) < high, body_kind


def test_transitions_ease_in_and_out() -> None:
    program = HandProgram(
        kind="transition", shape_a="relaxed", shape_b="fist", start=1.0, duration=1.0
    )
    spec = ClipSpec(frames=90, body=BodyProgram(), left=program, right=HandProgram())
    closure = _closure(_coordinates(render_clips([spec], FPS), 0, "left"))
    speed = np.abs(np.diff(closure))
    assert speed[:29].max() == 0 and speed[61:].max() == 0
    assert speed[30] < 0.1 * speed.max() and speed[59] < 0.1 * speed.max()


@pytest.mark.parametrize("count", [2, 3, 4, 5])
def test_counting_shows_the_numbers_in_order(count: int) -> None:
    program = HandProgram(
        kind="count_up", shape_a="fist", start=0.3, duration=0.8 * count, repeats=count
    )
    spec = ClipSpec(
        frames=int(FPS * (0.6 + 0.8 * count)), body=BodyProgram(), left=HandProgram(), right=program
    )
    labels = render_clips([spec], FPS).gesture_labels[:, 1]
    shown = [
        label for k, label in enumerate(labels) if label >= 0 and (k == 0 or label != labels[k - 1])
    ]
    assert [GESTURE_NAMES[label] for label in dict.fromkeys(shown)] == list(
        COUNT_CHAIN[: count + 1]
    )


@pytest.mark.parametrize("repeats", [1, 2, 3])
def test_open_close_closes_the_stated_number_of_times(repeats: int) -> None:
    program = HandProgram(
        kind="open_close",
        shape_a="spread",
        shape_b="fist",
        start=0.2,
        duration=1.0 * repeats,
        repeats=repeats,
    )
    spec = ClipSpec(
        frames=int(FPS * (0.5 + repeats)), body=BodyProgram(), left=program, right=HandProgram()
    )
    labels = render_clips([spec], FPS).gesture_labels[:, 0]
    closed = labels == GESTURE_NAMES.index("fist")
    assert np.count_nonzero(np.diff(closed.astype(int)) == 1) == repeats


def test_the_hands_are_as_jerky_as_real_captures(sampled) -> None:
    # The tremor is sized so that the hand joints' mean angular acceleration is the real
    # captures' (0.24 deg/frame^2 over the ten BOTH57M example clips); without the tremor the
    # programs alone are far stiller, so the bound can fail either way.
    from both2hands.evaluation.motion_quality import mean_angular_acceleration

    specs, batch = sampled
    hands = [_clip(batch, k, "hand_pose") for k in range(len(specs))]
    jerk = mean_angular_acceleration(hands)
    assert 0.24 / 1.5 < jerk < 0.24 * 1.5

    def calm(program: HandProgram) -> HandProgram:
        return replace(program, style=replace(program.style, tremor=0.0))

    still = [replace(spec, left=calm(spec.left), right=calm(spec.right)) for spec in specs[:100]]
    calm_batch = render_clips(still, FPS)
    assert (
        mean_angular_acceleration([_clip(calm_batch, k, "hand_pose") for k in range(100)])
        < jerk / 2
    )
