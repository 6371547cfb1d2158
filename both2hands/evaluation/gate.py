"""The gesture gate: does each hand do what its text asks, and move like a hand while it does?
(synthetic benchmark only)

For the test split and the held-out-phrasing split, every hand whose program is not the idle
relaxed hand is a *request*: a ``hold``, a ``transition`` or a movement program (``open_close``,
``count_up``, ``tap_index``, ``wiggle``, ``wave``, ``circle_thumb``). Its clip is generated from its
first hand sentence and its own body, all clips of a split in shared batches, each with the noise
a pipeline call for it alone would draw (``both2hands.generation``). A request is met when all
three hold:

1. **Shape** (holds and transitions): the per-finger-curl classifier's majority label over the
   frames where the ground truth holds the requested shape (a hold's shape, a transition's
   target) is that shape. On its own this is the gate's earlier figure, ``shape_only``.
2. **Sequence**: the ground truth's *held sequence* — the labels of its ``gesture_labels`` in
   order, unlabelled frames skipped, repeats collapsed (a transition ``A → B`` gives ``(A, B)``
   when the clip holds ``A`` before the change; open-close twice ``(a, b, a, b, a)``; counting up
   to three ``(fist, point, count_two, count_three)``; a wiggle ``(a,)``) — equals the generated
   hand's: its classifier labels over the whole clip, labels outside the wanted sequence dropped,
   runs shorter than ``MIN_RUN`` frames dropped, repeats collapsed. Timing is free, order and
   count are not.
3. **Motion**: the hand's jerk (mean angular acceleration of its 15 joints over the clip) is
   within ``JERK_BOUNDS`` of the ground truth's for the same clip and hand (too still and too
   jerky both fail), and its peak angular speed is at most ``PEAK_SPEED_BOUND`` times the ground
   truth's (no jumps between poses). Both compare ``max(value, floor)`` so that a ground-truth
   hand that barely moves does not demand an exactly motionless one.

Each split also scores, the same way, reference rows that need no model — ``real`` (the ground
truth), ``restyled`` (its programs with a hand style drawn afresh, as the data draws it),
``static_template`` and ``snapped`` (``references``) — and a ``wrong_text`` control: each
clip generated with the first hand sentence of another clip of the split (a fixed derangement),
with chance levels beside (``chance_levels``). Then a few prompts that no training template
produces are generated on one body. ``both2hands evaluate --gate`` runs it; ``format_gate`` prints
it, with breakdowns by program, by whether both hands are asked the same shape, by what the other
hand is asked and by the requested shape.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from both2hands.evaluation.gestures import GESTURE_NAMES, HAND_SIDES, classify_gestures
from both2hands.evaluation.motion_quality import angular_speed, mean_angular_acceleration
from both2hands.evaluation.references import (
    restyled_hands,
    snapped_hands,
    static_template_hands,
)
from both2hands.evaluation.shape_requests import (
    ShapeRequest,
    requested_shape,
    shape_requests,
)
from both2hands.motion import Motion, load_motion
from both2hands.motion.demo import demo_motion
from both2hands.motion.synthetic.shapes import NUM_GESTURES, NUM_HAND_JOINTS_ONE
from both2hands.motion.synthetic.store import read_split

__all__ = [
    "GATE_ROWS",
    "GATE_SPLITS",
    "JERK_BOUNDS",
    "JERK_FLOOR",
    "MIN_RUN",
    "NOVEL_PROMPTS",
    "PEAK_SPEED_BOUND",
    "PEAK_SPEED_FLOOR",
    "GateReport",
    "GateRow",
    "GestureRequest",
    "RequestScore",
    "SplitGate",
    "chance_levels",
    "derangement",
    "format_gate",
    "gesture_requests",
    "held_sequence",
    "run_gate",
    "score_requests",
]

GATE_SPLITS = ("test", "test_heldout_phrasing")
GATE_ROWS = ("generated", "wrong_text", "real", "restyled", "static_template", "snapped")
"""The rows of each split: the model, its wrong-text control, and four references."""
EXAMPLE_BODY = Path(__file__).resolve().parents[2] / "examples" / "body.npz"

JERK_BOUNDS = (1.0 / 3.0, 3.0)
"""A hand's jerk over the ground truth's (same clip and hand) must lie in this range."""
JERK_FLOOR = 0.01
"""Degrees / frame²: jerks are compared as ``max(jerk, JERK_FLOOR)``. The stillest ground-truth
holds (no tremor) are near this; the typical ground truth is 0.1 to 1."""
PEAK_SPEED_BOUND = 3.0
"""A hand's largest joint turn between two frames may be at most this many times the ground
truth's."""
PEAK_SPEED_FLOOR = 2.0
"""Degrees / frame (60° a second at 30 fps): peak speeds are compared as ``max(speed, floor)``."""
MIN_RUN = 4
"""Frames (0.13 s at 30 fps): shorter runs of one label in a generated hand are classifier
flicker, not a shape shown, and are left out of its held sequence."""

NOVEL_PROMPTS = (
    ("clench your right hand", "right", "fist"),
    ("show a thumbs up with your left hand", "left", "thumbs_up"),
    ("the right hand points at something with its index finger", "right", "point"),
    ("flash a peace sign with the right hand", "right", "v_sign"),
    ("squeeze both hands into fists", "left", "fist"),
    ("hold up the left hand, flat, fingers together", "left", "flat_palm"),
)
"""(prompt, hand, shape): phrasings that no training template produces."""


def _hand(hand_pose: np.ndarray, hand: int) -> np.ndarray:
    """Return one hand ``(frames, 15, 3)`` of both hands' axis-angle ``(frames, 30, 3)``."""
    return hand_pose[:, hand * NUM_HAND_JOINTS_ONE : (hand + 1) * NUM_HAND_JOINTS_ONE]


def _peak_speed(hand_pose: np.ndarray) -> float:
    return float(angular_speed(hand_pose).max())


def held_sequence(
    labels: np.ndarray, wanted: Sequence[int] | None = None, min_run: int = 1
) -> tuple[int, ...]:
    """Return the labels a hand holds, in order: ``labels`` ``(frames,)`` (indices into
    ``GESTURE_NAMES``, -1 unlabelled) without unlabelled frames, labels outside ``wanted`` (when
    given) and runs shorter than ``min_run`` frames, with repeats collapsed."""
    labels = np.asarray(labels, dtype=np.int64)
    keep = labels >= 0
    if wanted is not None:
        keep &= np.isin(labels, np.asarray(wanted, dtype=np.int64))
    labels = labels[keep]
    if not len(labels):
        return ()
    starts = np.flatnonzero(np.r_[True, labels[1:] != labels[:-1]])
    lengths = np.diff(np.r_[starts, len(labels)])
    sequence: list[int] = []
    for label in labels[starts[lengths >= min_run]]:
        if not sequence or sequence[-1] != label:
            sequence.append(int(label))
    return tuple(sequence)


@dataclass(frozen=True)
class GestureRequest:
    """What one hand of one clip is asked to do, and the ground truth's answer to score against."""

    clip: int
    """Position of the clip in the evaluated list."""
    hand: int
    """0 = left, 1 = right."""
    program: str
    """The hand's program kind (``both2hands.motion.synthetic.programs.HAND_PROGRAMS``)."""
    sequence: tuple[int, ...]
    """The ground truth's held sequence (``held_sequence`` of its ``gesture_labels``)."""
    target: ShapeRequest | None
    """The static shape asked for (holds and transitions), None for a movement program."""
    real_jerk: float
    """The ground-truth hand's mean angular acceleration over the clip, degrees / frame²."""
    real_peak_speed: float
    """The ground-truth hand's largest joint turn between two frames, degrees."""


def gesture_requests(
    records: Sequence[dict[str, Any]], clips: Sequence[Motion]
) -> list[GestureRequest]:
    """Return the requests of clips given their synthetic records (``{split}.json``).

    ``records[k]`` must be the record of ``clips[k]``. Every hand whose program is not the idle
    relaxed hand is a request, except a hold or transition whose shape the ground truth never
    reaches (as in ``shape_requests``) and a movement that never holds a labelled shape.
    """
    targets = {(r.clip, r.hand): r for r in shape_requests(records, clips)}
    requests = []
    for position, (record, clip) in enumerate(zip(records, clips, strict=True)):
        labels = clip.extras["gesture_labels"]
        for hand, side in enumerate(HAND_SIDES):
            program = record["spec"][side]
            static = requested_shape(program) is not None
            if program["kind"] == "hold" and not static:
                continue
            target = targets.get((position, hand))
            sequence = held_sequence(labels[:, hand])
            if (static and target is None) or not sequence:
                continue
            real = _hand(clip.hand_pose, hand)
            requests.append(
                GestureRequest(
                    clip=position,
                    hand=hand,
                    program=program["kind"],
                    sequence=sequence,
                    target=target,
                    real_jerk=mean_angular_acceleration(real),
                    real_peak_speed=_peak_speed(real),
                )
            )
    return requests


@dataclass(frozen=True)
class RequestScore:
    """How one row's hand answered one request."""

    shape_label: int | None
    """The majority label over the target's frames; None for a movement program."""
    shape_made: bool | None
    """Whether ``shape_label`` is the target (the ``shape_only`` criterion); None for a movement."""
    sequence: tuple[int, ...]
    """The hand's held sequence over the wanted labels (``held_sequence``, ``MIN_RUN``)."""
    sequence_matched: bool
    jerk_ratio: float
    """``max(jerk, JERK_FLOOR) / max(real jerk, JERK_FLOOR)``."""
    peak_speed_ratio: float
    """``max(peak speed, PEAK_SPEED_FLOOR) / max(real peak speed, PEAK_SPEED_FLOOR)``."""

    @property
    def too_still(self) -> bool:
        return self.jerk_ratio < JERK_BOUNDS[0]

    @property
    def too_jerky(self) -> bool:
        return self.jerk_ratio > JERK_BOUNDS[1]

    @property
    def jumps(self) -> bool:
        return self.peak_speed_ratio > PEAK_SPEED_BOUND

    @property
    def moves_like_a_hand(self) -> bool:
        return not (self.too_still or self.too_jerky or self.jumps)

    @property
    def met(self) -> bool:
        """Return whether the request is met: shape (if any), sequence and motion."""
        return self.shape_made is not False and self.sequence_matched and self.moves_like_a_hand


def score_request(hand_pose: np.ndarray, request: GestureRequest) -> RequestScore:
    """Return how the hands ``(frames, 30, 3)`` of the request's clip answer ``request``."""
    hand = _hand(np.asarray(hand_pose, dtype=np.float64), request.hand)
    labels = classify_gestures(hand, side=HAND_SIDES[request.hand])
    shape_label = None
    if request.target is not None:
        shape_label = int(
            np.bincount(labels[request.target.frames], minlength=NUM_GESTURES).argmax()
        )
    sequence = held_sequence(labels, wanted=request.sequence, min_run=MIN_RUN)
    return RequestScore(
        shape_label=shape_label,
        shape_made=None if request.target is None else shape_label == request.target.shape,
        sequence=sequence,
        sequence_matched=sequence == request.sequence,
        jerk_ratio=max(mean_angular_acceleration(hand), JERK_FLOOR)
        / max(request.real_jerk, JERK_FLOOR),
        peak_speed_ratio=max(_peak_speed(hand), PEAK_SPEED_FLOOR)
        / max(request.real_peak_speed, PEAK_SPEED_FLOOR),
    )


def score_requests(
    hand_poses: Sequence[np.ndarray] | Mapping[int, np.ndarray], requests: Sequence[GestureRequest]
) -> list[RequestScore]:
    """Return each request's score; ``hand_poses[k]`` is clip ``k``'s hands ``(frames, 30, 3)``
    (a list over the clips, or a mapping that holds at least the requested clips)."""
    return [score_request(hand_poses[request.clip], request) for request in requests]


@dataclass(frozen=True)
class GateRow:
    """One row's figures over a split's requests."""

    gesture_accuracy: float
    """Share of requests met (shape, sequence and motion): the gate."""
    shape_only: float
    """Share of the static-shape requests whose shape is made (the gate's earlier figure)."""
    sequence_matched: float
    moves_like_a_hand: float
    too_still: int
    too_jerky: int
    jumps: int
    median_jerk_ratio: float

    @classmethod
    def of(cls, scores: Sequence[RequestScore]) -> GateRow:
        """Return the figures of ``scores`` (one per request of a split)."""
        shapes = [s.shape_made for s in scores if s.shape_made is not None]
        return cls(
            gesture_accuracy=float(np.mean([s.met for s in scores])),
            shape_only=float(np.mean(shapes)) if shapes else float("nan"),
            sequence_matched=float(np.mean([s.sequence_matched for s in scores])),
            moves_like_a_hand=float(np.mean([s.moves_like_a_hand for s in scores])),
            too_still=sum(s.too_still for s in scores),
            too_jerky=sum(s.too_jerky for s in scores),
            jumps=sum(s.jumps for s in scores),
            median_jerk_ratio=float(np.median([s.jerk_ratio for s in scores])),
        )


def chance_levels(requests: Sequence[GestureRequest]) -> dict[str, float]:
    """Return what one text-blind answer scores: for ``gesture_accuracy`` the share of requests
    whose held sequence is the commonest one (made with real motion), for ``shape_only`` the
    share of static-shape requests asking for the commonest shape."""
    sequences = Counter(request.sequence for request in requests)
    shapes = Counter(request.target.shape for request in requests if request.target is not None)
    return {
        "gesture_accuracy": max(sequences.values()) / len(requests),
        "shape_only": max(shapes.values()) / shapes.total() if shapes else float("nan"),
    }


def derangement(texts: Sequence[str]) -> list[int]:
    """Return ``source`` with ``source[k] != k`` for all ``k``: clip ``k`` takes the text of clip
    ``(k + s) % n``, ``s`` the smallest shift that gives no clip a text equal to its own (1 when
    every shift does)."""
    n = len(texts)
    if n < 2:
        raise ValueError(f"A wrong-text control needs at least 2 clips, got {n}.")
    shift = next(
        (s for s in range(1, n) if all(texts[k] != texts[(k + s) % n] for k in range(n))), 1
    )
    return [(k + shift) % n for k in range(n)]


def same_or_not(labels: np.ndarray, requests: Sequence[ShapeRequest]) -> str:
    """Return accuracy on symmetric / asymmetric requests and what the misses were, given the
    classifier's label of each request (``requested_shape_labels``)."""
    wanted = {(r.clip, r.hand): r.shape for r in requests}
    counts = {"symmetric": [0, 0], "asymmetric": [0, 0]}
    misses = {"relaxed": 0, "other hand's shape": 0, "other": 0}
    for request, got in zip(requests, labels, strict=True):
        other = wanted.get((request.clip, 1 - request.hand))
        kind = "symmetric" if other == request.shape else "asymmetric"
        counts[kind][0] += got == request.shape
        counts[kind][1] += 1
        if got != request.shape:
            if GESTURE_NAMES[got] == "relaxed":
                misses["relaxed"] += 1
            elif other is not None and got == other:
                misses["other hand's shape"] += 1
            else:
                misses["other"] += 1
    parts = [f"{k} {c}/{n}" for k, (c, n) in counts.items()]
    parts.append("misses: " + ", ".join(f"{k} {v}" for k, v in misses.items()))
    return "; ".join(parts)


def _other_hand(program: dict, wanted: str) -> str:
    """Return the by-other-hand group of a request for ``wanted`` whose other hand runs
    ``program``."""
    target = requested_shape(program)
    if target is not None:
        return "same shape" if target == wanted else f"{program['kind']} to another shape"
    return "relaxed" if program["kind"] == "hold" else "movement"


def by_other_hand(records: list, requests: Sequence[ShapeRequest], labels: np.ndarray) -> str:
    """Return hits / requests (and misses left relaxed) grouped by what the other hand is asked:
    the same target shape, another shape held or transitioned to, staying relaxed, or a
    movement (circling the thumb, counting up, tapping, waving, wiggling, opening and closing)."""
    groups: dict[str, list[int]] = {}
    for request, got in zip(requests, labels, strict=True):
        program = records[request.clip]["spec"][HAND_SIDES[1 - request.hand]]
        counts = groups.setdefault(_other_hand(program, GESTURE_NAMES[request.shape]), [0, 0, 0])
        counts[0] += got == request.shape
        counts[1] += 1
        counts[2] += GESTURE_NAMES[got] == "relaxed"
    return "; ".join(f"{g} {h}/{n} ({r} relaxed)" for g, (h, n, r) in sorted(groups.items()))


def by_shape(requests: Sequence[ShapeRequest], labels: np.ndarray) -> str:
    """Return hits / requests per requested shape, the most requested first (ties by name), with
    what the misses were, the commonest first."""
    made: dict[str, Counter] = {}  # requested shape -> the labels it got
    for request, got in zip(requests, labels, strict=True):
        made.setdefault(GESTURE_NAMES[request.shape], Counter())[GESTURE_NAMES[got]] += 1
    parts = []
    for wanted, got in sorted(made.items(), key=lambda item: (-item[1].total(), item[0])):
        part = f"{wanted} {got[wanted]}/{got.total()}"
        misses = sorted((-n, label) for label, n in got.items() if label != wanted)
        if misses:
            part += " (misses: " + ", ".join(f"{label} {-n}" for n, label in misses) + ")"
        parts.append(part)
    return "; ".join(parts)


def by_program(requests: Sequence[GestureRequest], scores: Sequence[RequestScore]) -> str:
    """Return met / requests per program kind, the commonest first (ties by name), with how many
    missed each criterion (a miss can fail several)."""
    groups: dict[str, list[RequestScore]] = {}
    for request, score in zip(requests, scores, strict=True):
        groups.setdefault(request.program, []).append(score)
    parts = []
    for program, group in sorted(groups.items(), key=lambda item: (-len(item[1]), item[0])):
        failed = {
            "shape": sum(s.shape_made is False for s in group),
            "sequence": sum(not s.sequence_matched for s in group),
            "too still": sum(s.too_still for s in group),
            "too jerky": sum(s.too_jerky for s in group),
            "jumps": sum(s.jumps for s in group),
        }
        part = f"{program} {sum(s.met for s in group)}/{len(group)}"
        missed = [f"{name} {n}" for name, n in failed.items() if n]
        if missed:
            part += " (missed: " + ", ".join(missed) + ")"
        parts.append(part)
    return "; ".join(parts)


def _names(labels: Sequence[int]) -> list[str]:
    return [GESTURE_NAMES[label] for label in labels]


def _details(
    records: Sequence[dict[str, Any]],
    requests: Sequence[GestureRequest],
    scores: Mapping[str, Sequence[RequestScore]],
) -> list[dict[str, Any]]:
    """Return one JSON-ready entry per request: what was wanted and what each row did."""
    details = []
    for position, request in enumerate(requests):
        rows = {}
        for row, row_scores in scores.items():
            score = row_scores[position]
            rows[row] = {
                "met": score.met,
                "shape": None if score.shape_label is None else GESTURE_NAMES[score.shape_label],
                "sequence": _names(score.sequence),
                "jerk_ratio": round(score.jerk_ratio, 4),
                "peak_speed_ratio": round(score.peak_speed_ratio, 4),
            }
        details.append(
            {
                "clip": records[request.clip].get("index", request.clip),
                "hand": HAND_SIDES[request.hand],
                "program": request.program,
                "wanted": _names(request.sequence),
                "target": None if request.target is None else GESTURE_NAMES[request.target.shape],
                "rows": rows,
            }
        )
    return details


@dataclass
class SplitGate:
    """The gate on one split: each row's figures, the chance levels and the breakdowns."""

    requests: int
    shape_requests: int
    rows: dict[str, GateRow]
    """Per ``GATE_ROWS`` name."""
    chance: dict[str, float]
    """``chance_levels`` of the split's requests."""
    by_program: str
    same_or_not: str
    by_other_hand: str
    by_shape: str
    details: list[dict[str, Any]]
    """Per request: the wanted held sequence and each row's answer (``--out`` JSON)."""
    seconds: float

    @property
    def gesture_accuracy(self) -> float:
        """Return the generated row's gate figure."""
        return self.rows["generated"].gesture_accuracy

    @property
    def shape_only(self) -> float:
        """Return the generated row's shape-only figure (the gate's earlier definition)."""
        return self.rows["generated"].shape_only


@dataclass
class GateReport:
    """The gate's figures: per split, and the novel prompts (prompt, hand, got, wanted)."""

    splits: dict[str, SplitGate] = field(default_factory=dict)
    novel: list[tuple[str, str, str, str]] = field(default_factory=list)

    @property
    def novel_hits(self) -> int:
        return sum(got == wanted for _, _, got, wanted in self.novel)

    def to_dict(self) -> dict[str, Any]:
        return {
            "splits": {name: asdict(split) for name, split in self.splits.items()},
            "rule": {
                "jerk_bounds": list(JERK_BOUNDS),
                "jerk_floor": JERK_FLOOR,
                "peak_speed_bound": PEAK_SPEED_BOUND,
                "peak_speed_floor": PEAK_SPEED_FLOOR,
                "min_run": MIN_RUN,
            },
            "novel_prompts": [
                {"prompt": p, "hand": h, "got": g, "wanted": w} for p, h, g, w in self.novel
            ],
            "novel_hits": self.novel_hits,
        }


def _generate(pipe, texts: list[str], bodies: list, settings: dict[str, Any]) -> list[np.ndarray]:
    """Return the first sample's hands ``(frames, 30, 3)`` of each (text, body), in batches."""
    if not texts:
        return []
    results = pipe(text=texts, body=bodies, **settings)
    return [result.hand_pose[0].reshape(-1, 30, 3) for result in results]


def _split_gate(
    pipe, data: Path, split: str, max_clips: int | None, settings: dict[str, Any]
) -> SplitGate:
    start = time.perf_counter()
    stored = read_split(data, split)
    records = stored.records[:max_clips]
    clips = [stored.clip(k, f"{data}#{r['index']}") for k, r in enumerate(records)]
    requests = gesture_requests(records, clips)
    if not requests:
        raise ValueError(f"{data} {split}: no hand requests among its first {len(clips)} clips.")
    first_texts = [clip.texts["hand"][0] for clip in clips]
    wrong_source = derangement(first_texts)
    wanted = sorted({request.clip for request in requests})
    # One batched call for both: each request draws the noise of its own pipeline call.
    generated = _generate(
        pipe,
        [first_texts[k] for k in wanted] + [first_texts[wrong_source[k]] for k in wanted],
        [clips[k] for k in wanted] * 2,
        settings,
    )
    hand_poses = {
        "generated": dict(zip(wanted, generated[: len(wanted)], strict=True)),
        "wrong_text": dict(zip(wanted, generated[len(wanted) :], strict=True)),
        "real": [clip.hand_pose for clip in clips],
        "restyled": restyled_hands(records, stored.fps, seed=settings["seed"]),
        "static_template": static_template_hands(records, clips),
        "snapped": snapped_hands(clips),
    }
    scores = {row: score_requests(hand_poses[row], requests) for row in GATE_ROWS}
    targets = [request.target for request in requests if request.target is not None]
    # The breakdowns of the shape-only criterion read the same majority labels.
    shape_labels = np.array(
        [s.shape_label for s in scores["generated"] if s.shape_label is not None], dtype=np.int64
    )
    return SplitGate(
        requests=len(requests),
        shape_requests=len(targets),
        rows={row: GateRow.of(row_scores) for row, row_scores in scores.items()},
        chance=chance_levels(requests),
        by_program=by_program(requests, scores["generated"]),
        same_or_not=same_or_not(shape_labels, targets),
        by_other_hand=by_other_hand(records, targets, shape_labels),
        by_shape=by_shape(targets, shape_labels),
        details=_details(records, requests, scores),
        seconds=round(time.perf_counter() - start, 1),
    )


def run_gate(
    pipe,
    data: str | Path,
    splits: Sequence[str] = GATE_SPLITS,
    max_clips: int | None = 150,
    novel_body: Motion | str | Path | None = None,
    seed: int = 0,
    sampler: str = "dpm",
    num_steps: int | None = None,
    guidance: float | None = None,
    precision: str = "float32",
    body_branch: str | None = "diffusion",
    timing_temperature: float | None = None,
) -> GateReport:
    """Return the gate of ``pipe`` (a ``Both2HandsPipeline``) on the synthetic dataset ``data``.

    Args:
        splits: the splits scored (the gate: test and held-out phrasing).
        max_clips: the first clips of each split (the gate: 150); None for all. At least 2 (the
            wrong-text control needs another clip's text).
        novel_body: the body the novel prompts are generated on (default: the repository's
            ``examples/body.npz``, or the built-in demo motion where it is not there).
        seed, sampler, num_steps, guidance, precision, timing_temperature: as
            ``Both2HandsPipeline.__call__``.
        body_branch: ``"diffusion"`` (the gate), a plug-in's name, or None: the text branch
            alone projected onto each body (a diagnosis of the text branch, not the gate).
    """
    settings = dict(
        seed=seed,
        sampler=sampler,
        num_steps=num_steps,
        guidance=guidance,
        precision=precision,
        body_branch=body_branch,
        timing_temperature=timing_temperature,
    )
    report = GateReport()
    for split in splits:
        report.splits[split] = _split_gate(pipe, Path(data), split, max_clips, settings)
    if novel_body is None:
        novel_body = EXAMPLE_BODY if EXAMPLE_BODY.is_file() else demo_motion(300)
    body = novel_body if isinstance(novel_body, Motion) else load_motion(novel_body)
    prompts = [prompt for prompt, _, _ in NOVEL_PROMPTS]
    for (prompt, side, shape), hands in zip(
        NOVEL_PROMPTS, _generate(pipe, prompts, [body] * len(prompts), settings), strict=True
    ):
        labels = classify_gestures(_hand(hands, HAND_SIDES.index(side)), side=side)
        got = GESTURE_NAMES[np.bincount(labels, minlength=NUM_GESTURES).argmax()]
        report.novel.append((prompt, side, got, shape))
    return report


def _row_line(name: str, row: GateRow) -> str:
    return (
        f"  {name:<16}{row.gesture_accuracy:>6.3f}{row.shape_only:>12.3f}"
        f"{row.sequence_matched:>10.3f}{row.moves_like_a_hand:>8.3f}{row.too_still:>7d}"
        f"{row.too_jerky:>7d}{row.jumps:>7d}{row.median_jerk_ratio:>8.2f}"
    )


def format_gate(report: GateReport) -> str:
    """Return the gate as printed lines: per split its breakdowns, a table of its rows beside the
    chance levels, and the model's figures with their controls and the ``restyled`` row (what a
    model that makes the data's motion and draws its style as the data does scores); then the
    novel prompts."""
    lines = []
    for name, split in report.splits.items():
        lines += [
            f"  {name} by program: {split.by_program}",
            f"  {name} shape only: {split.same_or_not}",
            f"  {name} shape only, by the other hand: {split.by_other_hand}",
            f"  {name} shape only, by requested shape: {split.by_shape}",
            f"  {name} ({split.requests} hand requests, {split.shape_requests} of them for a "
            "static shape):",
            f"  {'row':<16}{'gate':>6}{'shape_only':>12}{'sequence':>10}{'motion':>8}"
            f"{'still':>7}{'jerky':>7}{'jumps':>7}{'jerk×':>8}",
            *(_row_line(row, figures) for row, figures in split.rows.items()),
            f"  {'chance':<16}{split.chance['gesture_accuracy']:>6.3f}"
            f"{split.chance['shape_only']:>12.3f}",
        ]
        wrong, restyled = split.rows["wrong_text"], split.rows["restyled"]
        lines.append(
            f"{name}: gesture_accuracy={split.gesture_accuracy:.3f} (wrong text "
            f"{wrong.gesture_accuracy:.3f}, chance {split.chance['gesture_accuracy']:.3f}, "
            f"restyled {restyled.gesture_accuracy:.3f}) over "
            f"{split.requests} hand requests; shape_only={split.shape_only:.3f} (wrong text "
            f"{wrong.shape_only:.3f}, chance {split.chance['shape_only']:.3f}) over "
            f"{split.shape_requests} ({split.seconds:.0f} s)"
        )
    for prompt, side, got, wanted in report.novel:
        lines.append(f"novel prompt {prompt!r}: {side} hand {got} (wanted {wanted})")
    lines.append(f"novel prompts: {report.novel_hits}/{len(report.novel)}")
    return "\n".join(lines)
