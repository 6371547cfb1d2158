"""Sampling of clip specifications, with the rules that couple the hands to the body.

A ``ClipSpec`` is the complete, deterministic description of a clip: rendering it involves no
randomness. Sampling draws the body program first, then each hand:

- a hand whose arm moves in a *coupled* body program (``COUPLED_SHAPES``) follows the arm with
  probability ``COUPLED_PROBABILITY``: its action is timed on the arm's events (the shape is
  reached when the arm reaches its pose; an open/close cycle closes as a raised arm reaches its
  top and reopens as it comes down; index taps or finger flaps fall on the arm's beats or waves)
  and its shape is drawn from that program's prior, which makes some shapes likely but never
  certain, so the text is still needed to know which gesture;
- any other hand is idle (relaxed and still) or runs an independent program at its own time;
- with probability ``SAME_PROBABILITY`` the right hand copies the left hand's program.
"""

from __future__ import annotations

import bisect
import itertools
from dataclasses import dataclass, replace

import numpy as np

from both2hands.motion.synthetic.body import BodyProgram, BodyStyle
from both2hands.motion.synthetic.programs import MAX_STYLE_PULL, MAX_TREMOR, HandProgram, HandStyle
from both2hands.motion.synthetic.shapes import COUNT_CHAIN, FINGERS, GESTURE_NAMES

__all__ = ["COUPLED_SHAPES", "ClipSpec", "sample_clip", "sample_hand_style"]

COUPLED_PROBABILITY = 0.85
SAME_PROBABILITY = 0.2
SAME_PROBABILITY_BOTH_ARMS = 0.5
IDLE_PROBABILITY = 0.45
MARGIN = 0.15  # seconds kept free at the start and end of a clip

BODY_WEIGHTS = {
    "rest": 0.14, "raise_arm": 0.12, "raise_both": 0.08, "point": 0.12, "wave_arm": 0.1,
    "clap": 0.1, "reach": 0.1, "shrug": 0.08, "beat": 0.16,
}  # fmt: skip
ONE_ARM = ("raise_arm", "point", "wave_arm", "reach")
OSCILLATION_HZ = {"wave_arm": (1.2, 2.0), "clap": (1.5, 2.5), "beat": (1.5, 2.5)}
# Target-shape prior of a hand that follows its arm, per body program.
COUPLED_SHAPES: dict[str, dict[str, float]] = {
    "raise_arm": {"fist": 0.4, "spread": 0.15, "point": 0.1, "thumbs_up": 0.1, "v_sign": 0.1,
                  "flat_palm": 0.05, "ok": 0.05, "rock": 0.05},
    "point": {"point": 0.7, "flat_palm": 0.08, "v_sign": 0.06, "thumbs_up": 0.06, "count_two": 0.05,
              "call_me": 0.05},
    "wave_arm": {"spread": 0.45, "flat_palm": 0.3, "v_sign": 0.1, "ok": 0.05, "relaxed": 0.1},
    "clap": {"flat_palm": 0.8, "spread": 0.1, "claw": 0.1},
    "reach": {"fist": 0.5, "pinch": 0.3, "claw": 0.1, "ok": 0.1},
    "shrug": {"spread": 0.5, "flat_palm": 0.3, "claw": 0.2},
    "beat": {"pinch": 0.3, "point": 0.25, "flat_palm": 0.2, "ok": 0.15, "fist": 0.1},
}  # fmt: skip
COUPLED_SHAPES["raise_both"] = COUPLED_SHAPES["raise_arm"]
INDEPENDENT_WEIGHTS = {
    "hold": 0.2, "transition": 0.18, "open_close": 0.12, "wiggle": 0.1, "tap_index": 0.1,
    "circle_thumb": 0.1, "wave": 0.08, "count_up": 0.12,
}  # fmt: skip
# Seconds per repeat (uniform range) and the repeat counts of each repeating program.
REPEAT_SECONDS = {
    "open_close": (0.7, 1.2), "wiggle": (0.35, 0.6), "tap_index": (0.35, 0.6),
    "circle_thumb": (0.6, 1.0), "wave": (0.35, 0.6), "count_up": (0.45, 0.8),
}  # fmt: skip
REPEATS = {"open_close": (1, 3), "wiggle": (3, 6), "tap_index": (1, 3), "circle_thumb": (1, 3),
           "wave": (1, 3), "count_up": (2, len(COUNT_CHAIN) - 1)}  # fmt: skip
# Base shape of each kind: fixed so that the text names everything the hand does.
BASE_SHAPE = {"open_close": "spread", "wiggle": "relaxed", "tap_index": "relaxed",
              "circle_thumb": "relaxed", "wave": "flat_palm", "count_up": "fist"}  # fmt: skip
POSTURE_SD = (2.0, 4.0, 4.0, 5.0, 5.0, 5.0, 5.0)  # degrees, per body.ARM_PARAMETERS


@dataclass(frozen=True)
class ClipSpec:
    """Everything that determines a clip: its length and the body and hand programs."""

    frames: int
    body: BodyProgram
    left: HandProgram
    right: HandProgram

    def hand(self, side: str) -> HandProgram:
        """Return the program of the ``side`` ("left"/"right") hand."""
        return self.left if side == "left" else self.right


def _pick(rng: np.random.Generator, weights: dict[str, float]) -> str:
    names = list(weights)
    cumulative = list(itertools.accumulate(weights.values()))
    return names[bisect.bisect_right(cumulative, rng.random() * cumulative[-1])]


def _uniform(rng: np.random.Generator, low: float, high: float) -> float:
    """Return a uniform draw in ``[low, high]``; ``high`` may fall below ``low`` by rounding."""
    return low + (high - low) * float(rng.random())


def _integer(rng: np.random.Generator, low: int, high: int) -> int:
    return int(rng.integers(low, high + 1))


def _body_style(rng: np.random.Generator) -> BodyStyle:
    def posture() -> tuple[float, ...]:
        return tuple(float(v) for v in rng.normal(0.0, POSTURE_SD))

    return BodyStyle(
        left_posture=posture(),
        right_posture=posture(),
        sway=_uniform(rng, 0.5, 1.5),
        sway_hz=_uniform(rng, 0.15, 0.4),
        phase=_uniform(rng, 0.0, 2 * np.pi),
    )


def _sample_body(rng: np.random.Generator, duration: float, speed: float) -> BodyProgram:
    kind = _pick(rng, BODY_WEIGHTS)
    side = "both"
    if kind in ONE_ARM:
        side = "left" if rng.random() < 0.5 else "right"
    elif kind == "beat":
        side = _pick(rng, {"left": 0.35, "right": 0.35, "both": 0.3})
    rise = min(_uniform(rng, 0.5, 1.0) * speed, 0.35 * duration)
    start = _uniform(rng, MARGIN, max(MARGIN, 0.3 * duration - rise / 2))
    hold = _uniform(rng, 0.6, 1.5) * speed
    returns = rng.random() < 0.5 and start + 2 * rise + hold <= duration - MARGIN
    low, high = OSCILLATION_HZ.get(kind, (2.0, 2.0))
    return BodyProgram(
        kind=kind, side=side, start=start, rise=rise, hold=hold, returns=bool(returns),
        amplitude=_uniform(rng, 0.85, 1.0), rate_hz=_uniform(rng, low, high) / speed,
        style=_body_style(rng),
    )  # fmt: skip


def sample_hand_style(rng: np.random.Generator) -> HandStyle:
    """Return a random hand style: how one clip's hand differs from the canonical shapes
    (``HandStyle``), which no text or body tells."""
    return HandStyle(
        anchor=GESTURE_NAMES[int(rng.integers(len(GESTURE_NAMES)))],
        pull=tuple(float(v) for v in rng.uniform(0.0, MAX_STYLE_PULL, len(FINGERS))),
        tremor=_uniform(rng, 0.0, MAX_TREMOR),
        tremor_hz=_uniform(rng, 6.0, 11.0),
        phase=_uniform(rng, 0.0, 2 * np.pi),
        finger_lag=_uniform(rng, 0.0, 0.06),
    )


def _coupled_hand(
    rng: np.random.Generator, body: BodyProgram, duration: float, style: HandStyle
) -> HandProgram:
    """Return a hand program timed on the arm's events, its shape drawn from the body's prior."""
    shape = _pick(rng, COUPLED_SHAPES[body.kind])
    if body.kind in ("raise_arm", "raise_both") and body.returns and rng.random() < 0.5:
        # Closes as the arm reaches its top, reopens as it comes back down.
        span = body.release + body.rise - body.start
        return HandProgram(
            kind="open_close", shape_a="spread", shape_b="fist", start=body.start, duration=span,
            ramp=min(body.rise / span, 0.5), style=style, coupled=True,
        )  # fmt: skip
    oscillating = {"beat": "tap_index", "wave_arm": "wave"}
    last = min(body.release + (body.rise if body.returns else 0.0), duration - MARGIN)
    repeats = min(REPEATS["tap_index"][1], int((last - body.ready) * body.rate_hz))
    if body.kind in oscillating and repeats >= 1 and rng.random() < 0.3:
        # One tap or finger flap on each beat or wave of the arm.
        kind = oscillating[body.kind]
        return HandProgram(
            kind=kind, shape_a=BASE_SHAPE[kind], start=body.ready, duration=repeats / body.rate_hz,
            repeats=repeats, amplitude=_uniform(rng, 0.85, 1.0), style=style, coupled=True,
        )  # fmt: skip
    first = "relaxed" if shape != "relaxed" else "fist"
    if body.kind == "reach":
        first = "spread"  # the hand opens on the way and grasps on arrival
    span = _uniform(rng, 0.5, 0.9) * body.rise
    finish = body.ready + (
        _uniform(rng, 0.1, 0.3) if body.kind == "reach" else _uniform(rng, -0.05, 0.05)
    )
    return HandProgram(
        kind="transition", shape_a=first, shape_b=shape, start=max(finish - span, 0.0),
        duration=span, style=style, coupled=True,
    )  # fmt: skip


def _independent_hand(
    rng: np.random.Generator, duration: float, speed: float, style: HandStyle
) -> HandProgram:
    """Return a hand program with its own timing, fitted inside the clip."""
    kind = _pick(rng, INDEPENDENT_WEIGHTS)
    available = duration - 2 * MARGIN
    if kind == "hold":
        shape = GESTURE_NAMES[1 + int(rng.integers(len(GESTURE_NAMES) - 1))]  # anything but relaxed
        return HandProgram(kind="hold", shape_a=shape, shape_b=shape, style=style)
    if kind == "transition":
        shape_a = (
            "relaxed"
            if rng.random() < 0.4
            else GESTURE_NAMES[int(rng.integers(len(GESTURE_NAMES)))]
        )
        others = [name for name in GESTURE_NAMES if name != shape_a]
        shape_b = others[int(rng.integers(len(others)))]
        span = min(_uniform(rng, 0.4, 1.0) * speed, available)
        start = _uniform(rng, MARGIN, MARGIN + available - span)
        return HandProgram(
            kind="transition",
            shape_a=shape_a,
            shape_b=shape_b,
            start=start,
            duration=span,
            style=style,
        )
    repeats = _integer(rng, *REPEATS[kind])
    span = min(repeats * _uniform(rng, *REPEAT_SECONDS[kind]) * speed, available)
    start = _uniform(rng, MARGIN, MARGIN + available - span)
    return HandProgram(
        kind=kind, shape_a=BASE_SHAPE[kind], shape_b="fist", start=start, duration=span,
        repeats=repeats, amplitude=_uniform(rng, 0.85, 1.0), ramp=_uniform(rng, 0.25, 0.45),
        style=style,
    )  # fmt: skip


def _sample_hand(
    rng: np.random.Generator, body: BodyProgram, side: str, duration: float, speed: float
) -> HandProgram:
    style = sample_hand_style(rng)
    if body.moves(side) and body.kind in COUPLED_SHAPES and rng.random() < COUPLED_PROBABILITY:
        return _coupled_hand(rng, body, duration, style)
    idle = IDLE_PROBABILITY / 2 if body.moves_both_arms else IDLE_PROBABILITY
    if rng.random() < idle:
        return HandProgram(style=style)
    return _independent_hand(rng, duration, speed, style)


def sample_clip(rng: np.random.Generator, frames: int, fps: float) -> ClipSpec:
    """Return a random clip of ``frames`` frames at ``fps``, with hands coupled to the body."""
    duration = frames / fps
    speed = _uniform(rng, 0.8, 1.25)  # >1 is slower: every duration of the clip is scaled
    body = _sample_body(rng, duration, speed)
    left = _sample_hand(rng, body, "left", duration, speed)
    right = _sample_hand(rng, body, "right", duration, speed)
    same = SAME_PROBABILITY_BOTH_ARMS if body.moves_both_arms else SAME_PROBABILITY
    if rng.random() < same:
        right = replace(left, style=right.style, coupled=left.coupled and body.moves("right"))
    return ClipSpec(frames=frames, body=body, left=left, right=right)
