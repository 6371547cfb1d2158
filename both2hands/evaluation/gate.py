"""The gesture gate: is the requested hand shape there? (synthetic benchmark only)

For the test split and the held-out-phrasing split, every clip whose description asks a hand for a
static shape (a ``hold``, or the target of a ``transition``) is generated from its first hand
sentence and its own body, all clips of a split in shared batches, each with the noise a
pipeline call for it alone would draw (``both2hands.generation``). The per-finger-curl
classifier's majority label over the frames where the ground truth holds the shape must be the
requested shape (``shape_requests``). Then a few prompts that no training template produces are
generated on one body. ``both2hands evaluate --gate`` runs it; ``format_gate`` prints it with three
breakdowns per split: by whether both hands are asked the same shape (with what the misses were),
by what the other hand is asked, and by the requested shape.
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from both2hands.evaluation.gestures import GESTURE_NAMES, HAND_SIDES, classify_gestures
from both2hands.evaluation.shape_requests import (
    ShapeRequest,
    requested_shape,
    requested_shape_labels,
    shape_requests,
)
from both2hands.motion import Motion, load_motion
from both2hands.motion.demo import demo_motion
from both2hands.motion.synthetic.store import read_split

__all__ = ["GATE_SPLITS", "NOVEL_PROMPTS", "GateReport", "format_gate", "run_gate"]

GATE_SPLITS = ("test", "test_heldout_phrasing")
EXAMPLE_BODY = Path(__file__).resolve().parents[2] / "examples" / "body.npz"

NOVEL_PROMPTS = (
    ("clench your right hand", "right", "fist"),
    ("show a thumbs up with your left hand", "left", "thumbs_up"),
    ("the right hand points at something with its index finger", "right", "point"),
    ("flash a peace sign with the right hand", "right", "v_sign"),
    ("squeeze both hands into fists", "left", "fist"),
    ("hold up the left hand, flat, fingers together", "left", "flat_palm"),
)
"""(prompt, hand, shape): phrasings that no training template produces."""


@dataclass
class SplitGate:
    """The gate on one split: accuracy over its shape requests, and the three breakdowns."""

    accuracy: float
    requests: int
    same_or_not: str
    by_other_hand: str
    by_shape: str
    seconds: float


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
            "splits": {name: vars(split) for name, split in self.splits.items()},
            "novel_prompts": [
                {"prompt": p, "hand": h, "got": g, "wanted": w} for p, h, g, w in self.novel
            ],
            "novel_hits": self.novel_hits,
        }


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
    requests = shape_requests(records, clips)
    wanted = sorted({request.clip for request in requests})
    generated = _generate(
        pipe, [clips[k].texts["hand"][0] for k in wanted], [clips[k] for k in wanted], settings
    )
    poses = dict(zip(wanted, generated, strict=True))
    hand_poses = [poses.get(k, np.zeros((clip.num_frames, 30, 3))) for k, clip in enumerate(clips)]
    # One labelling for the breakdowns and the accuracy (requested_shape_accuracy's definition).
    labels = requested_shape_labels(hand_poses, requests)
    return SplitGate(
        accuracy=float(np.mean(labels == [request.shape for request in requests])),
        requests=len(requests),
        same_or_not=same_or_not(labels, requests),
        by_other_hand=by_other_hand(records, requests, labels),
        by_shape=by_shape(requests, labels),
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
) -> GateReport:
    """Return the gate of ``pipe`` (a ``Both2HandsPipeline``) on the synthetic dataset ``data``.

    Args:
        splits: the splits scored (the gate: test and held-out phrasing).
        max_clips: the first clips of each split (the gate: 150); None for all.
        novel_body: the body the novel prompts are generated on (default: the repository's
            ``examples/body.npz``, or the built-in demo motion where it is not there).
        seed, sampler, num_steps, guidance, precision: as ``Both2HandsPipeline.__call__``.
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
        hand = hands[:, :15] if side == "left" else hands[:, 15:]
        labels = classify_gestures(hand, side=side)
        got = GESTURE_NAMES[np.bincount(labels, minlength=len(GESTURE_NAMES)).argmax()]
        report.novel.append((prompt, side, got, shape))
    return report


def format_gate(report: GateReport) -> str:
    """Return the gate as printed lines: breakdowns and accuracy per split, then the prompts."""
    lines = []
    for name, split in report.splits.items():
        lines += [
            f"  {name}: {split.same_or_not}",
            f"  {name} by the other hand: {split.by_other_hand}",
            f"  {name} by requested shape: {split.by_shape}",
            f"{name}: gesture_accuracy={split.accuracy:.3f} over {split.requests} hand requests "
            f"({split.seconds:.0f} s)",
        ]
    for prompt, side, got, wanted in report.novel:
        lines.append(f"novel prompt {prompt!r}: {side} hand {got} (wanted {wanted})")
    lines.append(f"novel prompts: {report.novel_hits}/{len(report.novel)}")
    return "\n".join(lines)
