"""Measure the shipped model's quality gate: is the requested hand shape there?

For the synthetic test split and the held-out-phrasing split, every clip whose description asks a
hand for a static shape (a `hold`, or the target of a `transition`) is generated from its first
hand sentence and its own body (text + body, DPM-Solver++ 20 steps, seed 0 unless --seed); the
per-finger-curl classifier's majority label over the frames where the ground truth holds the
shape must be the requested shape. Then a few prompts that are not in the training set at all are generated on the
example body. Prints one line per figure, and per split three breakdowns: by whether both hands
are asked the same shape (with what the misses were), by what the other hand is asked, and by
the requested shape.

Usage: python scripts/check_gestures.py [--checkpoint DIR] [--data data/synthetic] [--max-clips 150]
       [--sampler dpm] [--steps N] [--guidance S] [--precision float32|bfloat16] [--seed 0]
       [--body-branch diffusion|bilateral|none]

``--body-branch none`` generates from the text alone on each clip's body (the text branch
projected onto it, no blending): a diagnosis of the text branch, not the gate.
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from pathlib import Path

import numpy as np

from both2hands import Both2HandsPipeline
from both2hands.config import PRECISIONS
from both2hands.evaluation import GESTURE_NAMES, classify_gestures
from both2hands.evaluation.gestures import HAND_SIDES
from both2hands.evaluation.shape_requests import (
    requested_shape,
    requested_shape_labels,
    shape_requests,
)
from both2hands.motion import Motion, load_motion
from both2hands.motion.synthetic import load_synthetic_split

# (prompt, hand, shape): phrasings that no training template produces.
NOVEL_PROMPTS = (
    ("clench your right hand", "right", "fist"),
    ("show a thumbs up with your left hand", "left", "thumbs_up"),
    ("the right hand points at something with its index finger", "right", "point"),
    ("flash a peace sign with the right hand", "right", "v_sign"),
    ("squeeze both hands into fists", "left", "fist"),
    ("hold up the left hand, flat, fingers together", "left", "flat_palm"),
)


def _generate(pipe: Both2HandsPipeline, text: str, body, args: argparse.Namespace) -> np.ndarray:
    """Return the first sample's hand pose ``(frames, 90)`` under the script's settings."""
    kwargs = dict(
        text=text,
        seed=args.seed,
        sampler=args.sampler,
        num_steps=args.steps,
        guidance=args.guidance,
        precision=args.precision,
    )
    if args.body_branch == "none":
        # The text branch alone on a still body: its local hands are what it generated
        # (projection and inverse kinematics onto any body give them back).
        frames = body.num_frames if isinstance(body, Motion) else load_motion(body).num_frames
        return pipe(body=None, num_frames=frames, **kwargs).hand_pose[0]
    return pipe(body=body, body_branch=args.body_branch, **kwargs).hand_pose[0]


def _breakdown(labels: np.ndarray, requests: list) -> str:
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


def _by_other_hand(records: list, requests: list, labels: np.ndarray) -> str:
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


def _by_shape(requests: list, labels: np.ndarray) -> str:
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


def _split_accuracy(
    pipe: Both2HandsPipeline, data: Path, split: str, max_clips: int, args: argparse.Namespace
) -> tuple[float, int]:
    records = json.loads((data / f"{split}.json").read_text())[:max_clips]
    clips = load_synthetic_split(data, split)[:max_clips]
    requests = shape_requests(records, clips)
    wanted = sorted({request.clip for request in requests})
    poses = {}
    for index in wanted:
        clip = clips[index]
        pose = _generate(pipe, clip.texts["hand"][0], clip, args)
        poses[index] = pose.reshape(clip.num_frames, 30, 3)
    hand_poses = [
        poses.get(index, np.zeros((clip.num_frames, 30, 3))) for index, clip in enumerate(clips)
    ]
    # One labelling for the breakdown and the accuracy (requested_shape_accuracy's definition).
    labels = requested_shape_labels(hand_poses, requests)
    print(f"  {split}: {_breakdown(labels, requests)}")
    print(f"  {split} by the other hand: {_by_other_hand(records, requests, labels)}")
    print(f"  {split} by requested shape: {_by_shape(requests, labels)}")
    return float(np.mean(labels == [request.shape for request in requests])), len(requests)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=None)
    parser.add_argument("--data", type=Path, default=Path("data/synthetic"))
    parser.add_argument("--max-clips", type=int, default=150)
    parser.add_argument("--sampler", default="dpm")
    parser.add_argument("--steps", type=int, default=None, help="default: the sampler's")
    parser.add_argument("--body", default="examples/body.npz")
    parser.add_argument("--guidance", type=float, default=None, help="default: the model's")
    parser.add_argument("--precision", choices=PRECISIONS, default="float32")
    parser.add_argument("--seed", type=int, default=0, help="the sampling noise (the gate: 0)")
    parser.add_argument(
        "--body-branch", default="diffusion", help="diffusion (default), bilateral, or none"
    )
    args = parser.parse_args()
    pipe = Both2HandsPipeline.from_pretrained(args.checkpoint)
    for split in ("test", "test_heldout_phrasing"):
        start = time.perf_counter()
        accuracy, count = _split_accuracy(pipe, args.data, split, args.max_clips, args)
        print(
            f"{split}: gesture_accuracy={accuracy:.3f} over {count} hand requests ({time.perf_counter() - start:.0f} s)"
        )
    hits = 0
    for prompt, side, shape in NOVEL_PROMPTS:
        pose = _generate(pipe, prompt, args.body, args)
        hand = (
            pose.reshape(-1, 30, 3)[:, :15] if side == "left" else pose.reshape(-1, 30, 3)[:, 15:]
        )
        labels = classify_gestures(hand, side=side)
        got = GESTURE_NAMES[np.bincount(labels, minlength=len(GESTURE_NAMES)).argmax()]
        hits += got == shape
        print(f"novel prompt {prompt!r}: {side} hand {got} (wanted {shape})")
    print(f"novel prompts: {hits}/{len(NOVEL_PROMPTS)}")


if __name__ == "__main__":
    main()
