"""Per-hand gesture programs over time, rendered for many clips at once.

A program says what one hand does during a clip. Every program reduces, frame by frame, to a blend
between two key poses ``a`` and ``b`` with one weight per finger (``coordinates = a + w (b - a)``),
plus, for thumb circles, a blend of the thumb towards a point moving on a circle. All blends are
convex and all key poses and the circle lie inside ``ANATOMICAL_RANGES``, so every frame does too.

Rendering is vectorised: the frames of all clips are one flat axis; each program kind is computed
once for all frames that use it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from both2hands.motion.synthetic.shapes import (
    COUNT_CHAIN,
    FINGER_OF_JOINT,
    FINGERS,
    JOINTS_PER_FINGER,
    KEY_COORDINATES,
    NUM_GESTURES,
    THUMB,
    key_index,
)

__all__ = [
    "HAND_PROGRAMS",
    "MAX_STYLE_PULL",
    "MAX_TREMOR",
    "HandFrames",
    "HandProgram",
    "HandStyle",
    "ease",
    "pulse_train",
    "render_hands",
]

HAND_PROGRAMS = (
    "hold", "transition", "open_close", "wiggle", "tap_index", "circle_thumb", "wave", "count_up",
)  # fmt: skip
MAX_STYLE_PULL = 0.15  # largest per-finger blend of a clip's shapes towards its style anchor
MAX_TREMOR = 0.025  # largest tremor blend towards the relaxed pose (real captures' jerk)
DECISION_DECIMALS = 9  # floats from platform math (cos, sin) are rounded before a discrete choice
LABEL_TOLERANCE = 0.02  # a frame is labelled with a key pose when every weight is this close to it
WIGGLE_DEPTH = 0.45  # wiggling fingers curl this far towards a fist
TAP_DEPTH = 0.6  # a tapping index curls this far towards a fist
COUNT_STEP_RAMP = 0.4  # fraction of each counting step spent changing shape
ENVELOPE_RAMP = 0.2  # fraction of a repeating program spent fading in and out
# Thumb circles: the CMC (palmar, radial) centre and radii in radians; distal joints slightly bent.
CIRCLE_CENTRE = np.radians([25.0, 5.0])
CIRCLE_RADII = np.radians([20.0, 25.0])
CIRCLE_DISTAL_FLEXION = np.radians(15.0)
THUMB_JOINTS = slice(THUMB * JOINTS_PER_FINGER, (THUMB + 1) * JOINTS_PER_FINGER)
INDEX = FINGERS.index("index")
RELAXED = KEY_COORDINATES[key_index("relaxed")]
# Each joint trembles with its own phase (radians), so the hand does not shake as one block.
TREMOR_JOINT_PHASE = 1.7 * np.arange(len(FINGER_OF_JOINT))


@dataclass(frozen=True)
class HandStyle:
    """How one clip's hand differs from the canonical shapes; all values are small by design.

    Attributes:
        anchor: key pose every shape of this clip is pulled towards.
        pull: per-finger blend towards ``anchor``, each in ``[0, MAX_STYLE_PULL]`` (5 values).
        tremor: peak blend towards the relaxed pose of the tremor, in ``[0, MAX_TREMOR]``.
        tremor_hz: tremor frequency.
        phase: phase offset of tremor and oscillations, radians.
        finger_lag: seconds between successive fingers starting a transition.
    """

    anchor: str = "relaxed"
    pull: tuple[float, ...] = (0.0,) * len(FINGERS)
    tremor: float = 0.0
    tremor_hz: float = 9.0
    phase: float = 0.0
    finger_lag: float = 0.0


@dataclass(frozen=True)
class HandProgram:
    """What one hand does during a clip; times in seconds from the clip's first frame.

    Kinds (``shape_a`` is the base pose of every kind):

    - ``hold``: keep ``shape_a``.
    - ``transition``: ease from ``shape_a`` to ``shape_b`` over ``[start, start + duration]``.
    - ``open_close``: close from ``shape_a`` to ``shape_b`` and reopen, ``repeats`` times; each
      cycle spends ``ramp`` of its time closing and ``ramp`` opening; ``amplitude`` is the depth.
    - ``wiggle``: the four fingers curl and uncurl one after another, ``repeats`` cycles.
    - ``tap_index``: the index finger taps ``repeats`` times.
    - ``circle_thumb``: the thumb circles ``repeats`` times, the other fingers stay in ``shape_a``.
    - ``wave``: the fingers bend together at the knuckles ``repeats`` times.
    - ``count_up``: from a fist, show one finger, two, ... up to ``repeats`` (2 to 5).

    ``coupled`` records that the sampler timed the program on its arm's motion (rendering ignores
    it).
    """

    kind: str = "hold"
    shape_a: str = "relaxed"
    shape_b: str = "relaxed"
    start: float = 0.0
    duration: float = 1.0
    repeats: int = 1
    amplitude: float = 1.0
    ramp: float = 0.35
    style: HandStyle = field(default_factory=HandStyle)
    coupled: bool = False

    def __post_init__(self) -> None:
        if self.kind not in HAND_PROGRAMS:
            raise ValueError(
                f"Unknown hand program {self.kind!r}; expected one of {', '.join(HAND_PROGRAMS)}."
            )
        for name in (self.shape_a, self.shape_b, self.style.anchor):
            key_index(name)
        if (
            self.duration <= 0
            or self.repeats < 1
            or not 0 < self.amplitude <= 1
            or not 0 < self.ramp <= 0.5
        ):
            raise ValueError(f"Invalid timing of hand program {self}.")
        if self.kind == "count_up" and not 2 <= self.repeats < len(COUNT_CHAIN):
            raise ValueError(f"count_up counts to 2..{len(COUNT_CHAIN) - 1}, got {self.repeats}.")

    @classmethod
    def from_dict(cls, program: dict[str, Any]) -> HandProgram:
        """Return the program of ``program``, as ``dataclasses.asdict`` wrote it (a dataset
        record's ``spec["left"]`` or ``spec["right"]``; JSON gives the style's ``pull`` as a list)."""
        style = dict(program["style"])
        style["pull"] = tuple(float(v) for v in style["pull"])
        return cls(**{**program, "style": HandStyle(**style)})

    @property
    def is_idle(self) -> bool:
        """Return whether the hand just stays relaxed (the state of a hand a text does not name)."""
        return self.kind == "hold" and self.shape_a == "relaxed"


@dataclass(frozen=True)
class HandFrames:
    """One hand rendered on a flat frame axis.

    Attributes:
        coordinates: ``(frames, 15, 3)`` anatomical coordinates (see ``shapes``), radians.
        labels: ``(frames,)`` int, the gesture (index into ``GESTURE_NAMES``) the hand is holding,
            or -1 while it moves between shapes.
    """

    coordinates: np.ndarray
    labels: np.ndarray


@dataclass(frozen=True)
class _Table:
    """Hand programs as columns (one row per clip, or per frame after ``take``)."""

    kind: np.ndarray
    shape_a: np.ndarray
    shape_b: np.ndarray
    start: np.ndarray
    duration: np.ndarray
    repeats: np.ndarray
    amplitude: np.ndarray
    ramp: np.ndarray
    anchor: np.ndarray
    pull: np.ndarray
    tremor: np.ndarray
    tremor_hz: np.ndarray
    phase: np.ndarray
    finger_lag: np.ndarray

    @classmethod
    def from_programs(cls, programs: Sequence[HandProgram]) -> _Table:
        def column(get: Callable[[HandProgram], object], dtype: type) -> np.ndarray:
            return np.array([get(program) for program in programs], dtype=dtype)

        return cls(
            kind=column(lambda p: HAND_PROGRAMS.index(p.kind), np.int64),
            shape_a=column(lambda p: key_index(p.shape_a), np.int64),
            shape_b=column(lambda p: key_index(p.shape_b), np.int64),
            start=column(lambda p: p.start, np.float64),
            duration=column(lambda p: p.duration, np.float64),
            repeats=column(lambda p: p.repeats, np.int64),
            amplitude=column(lambda p: p.amplitude, np.float64),
            ramp=column(lambda p: p.ramp, np.float64),
            anchor=column(lambda p: key_index(p.style.anchor), np.int64),
            pull=column(lambda p: p.style.pull, np.float64).reshape(len(programs), len(FINGERS)),
            tremor=column(lambda p: p.style.tremor, np.float64),
            tremor_hz=column(lambda p: p.style.tremor_hz, np.float64),
            phase=column(lambda p: p.style.phase, np.float64),
            finger_lag=column(lambda p: p.style.finger_lag, np.float64),
        )

    def take(self, rows: np.ndarray) -> _Table:
        return _Table(**{f.name: getattr(self, f.name)[rows] for f in fields(self)})


def ease(x: np.ndarray) -> np.ndarray:
    """Return the cosine ease-in/out of ``x`` clipped to ``[0, 1]``: 0 → 0, 1 → 1, flat at both."""
    return 0.5 - 0.5 * np.cos(np.pi * np.clip(x, 0.0, 1.0))


def pulse_train(progress: np.ndarray, repeats: np.ndarray, ramp: np.ndarray) -> np.ndarray:
    """Return ``repeats`` eased pulses (rise, plateau, fall) over ``progress`` in ``[0, 1]``."""
    cycle = progress * repeats
    cycle = cycle - np.floor(cycle)
    return ease(cycle / ramp) * (1.0 - ease((cycle - (1.0 - ramp)) / ramp))


def _envelope(progress: np.ndarray) -> np.ndarray:
    return ease(progress / ENVELOPE_RAMP) * (
        1.0 - ease((progress - 1.0 + ENVELOPE_RAMP) / ENVELOPE_RAMP)
    )


def _progress(table: _Table, time: np.ndarray) -> np.ndarray:
    return np.clip((time - table.start) / table.duration, 0.0, 1.0)


def _constant_keys(table: _Table, name: str) -> tuple[np.ndarray, np.ndarray]:
    return table.shape_a, np.full_like(table.shape_a, key_index(name))


_Weights = tuple[np.ndarray, np.ndarray, np.ndarray]  # key a (n,), key b (n,), weights (n, 5)


def _hold(table: _Table, time: np.ndarray) -> _Weights:
    return table.shape_a, table.shape_a, np.zeros((len(time), len(FINGERS)))


def _transition(table: _Table, time: np.ndarray) -> _Weights:
    finger_delay = np.array([0.0, 1.0, 3.0, 2.0, 0.0])  # index, middle, pinky, ring, thumb
    delayed = time[:, None] - (table.finger_lag[:, None] * finger_delay)
    progress = (delayed - table.start[:, None]) / table.duration[:, None]
    return table.shape_a, table.shape_b, ease(progress)


def _open_close(table: _Table, time: np.ndarray) -> _Weights:
    depth = table.amplitude * pulse_train(_progress(table, time), table.repeats, table.ramp)
    return table.shape_a, table.shape_b, np.repeat(depth[:, None], len(FINGERS), axis=1)


def _wiggle(table: _Table, time: np.ndarray) -> _Weights:
    progress = _progress(table, time)
    finger_offset = np.array([0.0, 0.25, 0.75, 0.5, 0.0])  # cycles behind the index finger
    wave = 0.5 - 0.5 * np.cos(
        2 * np.pi * (progress[:, None] * table.repeats[:, None] - finger_offset)
    )
    weights = (WIGGLE_DEPTH * table.amplitude * _envelope(progress))[:, None] * wave
    weights[:, THUMB] = 0.0
    return (*_constant_keys(table, "fist"), weights)


def _tap_index(table: _Table, time: np.ndarray) -> _Weights:
    weights = np.zeros((len(time), len(FINGERS)))
    taps = pulse_train(_progress(table, time), table.repeats, np.full_like(table.ramp, 0.5))
    weights[:, INDEX] = TAP_DEPTH * table.amplitude * taps
    return (*_constant_keys(table, "fist"), weights)


def _wave(table: _Table, time: np.ndarray) -> _Weights:
    flaps = table.amplitude * pulse_train(
        _progress(table, time), table.repeats, np.full_like(table.ramp, 0.5)
    )
    weights = np.repeat(flaps[:, None], len(FINGERS), axis=1)
    weights[:, THUMB] = 0.0
    return (*_constant_keys(table, "knuckles_bent"), weights)


def _count_up(table: _Table, time: np.ndarray) -> _Weights:
    chain = np.array([key_index(name) for name in COUNT_CHAIN])
    steps = _progress(table, time) * table.repeats
    step = np.minimum(np.floor(steps).astype(np.int64), table.repeats - 1)
    weight = ease((steps - step) / COUNT_STEP_RAMP)
    return chain[step], chain[step + 1], np.repeat(weight[:, None], len(FINGERS), axis=1)


_KIND_WEIGHTS: dict[str, Callable[[_Table, np.ndarray], _Weights]] = {
    "hold": _hold,
    "transition": _transition,
    "open_close": _open_close,
    "wiggle": _wiggle,
    "tap_index": _tap_index,
    "circle_thumb": _hold,
    "wave": _wave,
    "count_up": _count_up,
}


def _keys_and_weights(frames: _Table, time: np.ndarray) -> _Weights:
    key_a = np.empty(len(time), dtype=np.int64)
    key_b = np.empty(len(time), dtype=np.int64)
    weights = np.empty((len(time), len(FINGERS)))
    for kind, weights_of in _KIND_WEIGHTS.items():
        rows = np.flatnonzero(frames.kind == HAND_PROGRAMS.index(kind))
        if len(rows):
            key_a[rows], key_b[rows], weights[rows] = weights_of(frames.take(rows), time[rows])
    return key_a, key_b, weights


def _circle_thumb(frames: _Table, time: np.ndarray, coordinates: np.ndarray) -> np.ndarray:
    """Blend the thumb towards its circle target in place; return the blend ``(frames,)``."""
    blend = np.zeros(len(time))
    rows = np.flatnonzero(frames.kind == HAND_PROGRAMS.index("circle_thumb"))
    if not len(rows):
        return blend
    circling = frames.take(rows)
    progress = _progress(circling, time[rows])
    angle = 2 * np.pi * progress * circling.repeats + circling.phase
    radii = circling.amplitude[:, None] * CIRCLE_RADII
    target = np.zeros((len(rows), JOINTS_PER_FINGER, 3))
    target[:, 0, :2] = CIRCLE_CENTRE + radii * np.stack((np.cos(angle), np.sin(angle)), axis=1)
    target[:, 1:, 0] = CIRCLE_DISTAL_FLEXION
    blend[rows] = _envelope(progress)
    thumb = coordinates[rows, THUMB_JOINTS]
    coordinates[rows, THUMB_JOINTS] = thumb + blend[rows, None, None] * (target - thumb)
    return blend


def _labels(
    key_a: np.ndarray, key_b: np.ndarray, weights: np.ndarray, thumb_blend: np.ndarray
) -> np.ndarray:
    # Decided on rounded values: the weights come from cosines, whose last bits differ between
    # platforms' math libraries, and a label must not.
    thumb_blend = np.round(thumb_blend, DECISION_DECIMALS)
    weights = np.round(weights, DECISION_DECIMALS)
    still = thumb_blend <= LABEL_TOLERANCE
    at_a = still & np.all(weights <= LABEL_TOLERANCE, axis=1)
    at_b = still & np.all(weights >= 1.0 - LABEL_TOLERANCE, axis=1)
    labels = np.where(at_a, key_a, np.where(at_b, key_b, -1))
    return np.where(labels < NUM_GESTURES, labels, -1)


def render_hands(programs: Sequence[HandProgram], clip: np.ndarray, time: np.ndarray) -> HandFrames:
    """Return one hand rendered for every frame.

    Args:
        programs: one program per clip.
        clip: ``(frames,)`` int, the clip of each frame.
        time: ``(frames,)`` seconds since the clip's first frame.
    """
    table = _Table.from_programs(programs)
    pull = table.pull[:, None, FINGER_OF_JOINT, None]  # (clips, 1, 15, 1)
    styled_keys = KEY_COORDINATES + pull * (
        KEY_COORDINATES[table.anchor][:, None] - KEY_COORDINATES
    )
    frames = table.take(clip)
    key_a, key_b, weights = _keys_and_weights(frames, time)
    pose_a, pose_b = styled_keys[clip, key_a], styled_keys[clip, key_b]
    coordinates = pose_a + weights[:, FINGER_OF_JOINT, None] * (pose_b - pose_a)
    thumb_blend = _circle_thumb(frames, time, coordinates)
    tremble = 0.5 + 0.5 * np.sin(
        2 * np.pi * frames.tremor_hz[:, None] * time[:, None]
        + frames.phase[:, None]
        + TREMOR_JOINT_PHASE
    )
    coordinates += (frames.tremor[:, None] * tremble)[..., None] * (RELAXED - coordinates)
    return HandFrames(coordinates=coordinates, labels=_labels(key_a, key_b, weights, thumb_blend))
