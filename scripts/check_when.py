"""How closely a model with timing bins follows ``when``: told a time, does the hand move then?

Usage: python scripts/check_when.py [--checkpoint MODEL] [--data data/synthetic] [--split val]
    [--clips 100] [--fractions 0.15 0.5 0.85] [--seed 0] [--out when.json]

For every hand of the split's first clips that the gate asks to move (a transition, an
open-close, a count or a movement: every gesture request but the holds), the clip's body is
generated with its first hand sentence, once with the model's own timing and once per fraction
with ``when={hand: fraction}``. Each generated hand's activity tenth is measured as training
measures it (``activity_bins``: the tenth of the clip that holds the centroid of the hand's
frame-to-frame change, here of its joint rotations), and printed beside the tenth it was told:
the mean distance in tenths and the share within one tenth. The model's own timing is compared
with the ground truth's tenth.

A hand that never makes the motion asked for (a transition that holds its second shape on
every frame) still has a centroid, wherever its small changes fall, so each row also gives the
share of hands whose held sequence of shapes is the ground truth's (the gesture gate's
sequence criterion, ``gate.score_request``), and the share within one tenth among those alone.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from both2hands.config import HAND_NAMES
from both2hands.evaluation.gate import gesture_requests, score_request
from both2hands.evaluation.provenance import provenance
from both2hands.models.denoiser import activity_bins
from both2hands.motion.synthetic.store import read_split
from both2hands.pipeline import DEFAULT_MODEL_PATH, Both2HandsPipeline


def hand_bin(hand_pose: np.ndarray, hand: int, bins: int) -> int:
    """Return the activity bin of one hand of ``hand_pose`` ``(frames, 30, 3)`` (axis-angle)."""
    rotations = torch.as_tensor(np.asarray(hand_pose, dtype=np.float32)).reshape(1, -1, 30, 3)
    return int(activity_bins(rotations, bins)[0, hand])


def _summary(measured: tuple[list[int], list[bool]], wanted: list[int]) -> dict:
    bins, made = measured
    distance = np.abs(np.asarray(bins) - np.asarray(wanted))
    made_mask = np.asarray(made, dtype=bool)
    return {
        "hands": len(bins),
        "mean_distance": round(float(distance.mean()), 3),
        "within_one": round(float((distance <= 1).mean()), 3),
        "made_sequence": round(float(made_mask.mean()), 3),
        "within_one_made": (
            round(float((distance[made_mask] <= 1).mean()), 3) if made_mask.any() else None
        ),
        "measured_bins": [int(b) for b in bins],
        "made": [bool(m) for m in made],
    }


def check_when(
    pipe: Both2HandsPipeline,
    data: str | Path,
    split: str,
    clips: int,
    fractions: list[float],
    seed: int = 0,
) -> dict:
    """Return the measurements of the module docstring as a JSON-ready dict."""
    bins = pipe.model.config.text_denoiser.timing_bins
    if not bins:
        raise ValueError("check_when needs a model with timing bins (text_denoiser.timing_bins).")
    stored = read_split(data, split)
    records = stored.records[:clips]
    motions = [stored.clip(k, f"{data}#{r['index']}") for k, r in enumerate(records)]
    requests = [r for r in gesture_requests(records, motions) if r.program != "hold"]
    if not requests:
        raise ValueError(f"{data} {split}: no moving hands among its first {len(motions)} clips.")
    texts = [motions[r.clip].texts["hand"][0] for r in requests]
    bodies = [motions[r.clip] for r in requests]
    truth = [hand_bin(motions[r.clip].hand_pose, r.hand, bins) for r in requests]

    def measured(fraction: float | None) -> tuple[list[int], list[bool]]:
        """The activity bin of every request's hand, generated told ``fraction`` (None: not
        told), and whether it held the ground truth's sequence; one batched call per hand."""
        found, made = [0] * len(requests), [False] * len(requests)
        for hand, name in enumerate(HAND_NAMES):
            mine = [k for k, r in enumerate(requests) if r.hand == hand]
            if not mine:
                continue
            when = None if fraction is None else {name: fraction}
            results = pipe(
                text=[texts[k] for k in mine], body=[bodies[k] for k in mine], seed=seed, when=when
            )
            for k, result in zip(mine, results, strict=True):
                hand_pose = result.hand_pose[0].reshape(-1, 30, 3)
                found[k] = hand_bin(hand_pose, hand, bins)
                made[k] = score_request(hand_pose, requests[k]).sequence_matched
        return found, made

    report = {
        "data": str(data),
        "split": split,
        "clips": len(motions),
        "bins": bins,
        "seed": seed,
        "ground_truth_bins": truth,
        "own_timing": _summary(measured(None), truth),
        "told": {},
    }
    for fraction in fractions:
        told = min(int(fraction * bins), bins - 1)
        wanted = [told] * len(requests)
        report["told"][str(fraction)] = {"bin": told, **_summary(measured(fraction), wanted)}
    return report


def format_report(report: dict) -> str:
    lines = [
        f"{report['data']} {report['split']}: {report['own_timing']['hands']} moving hands of the "
        f"first {report['clips']} clips, seed {report['seed']}",
        "timing                  | wanted tenth | mean distance (tenths) | within one tenth | "
        "made the sequence | within one, of those",
    ]

    def tail(row: dict) -> str:
        of_made = "—" if row["within_one_made"] is None else f"{row['within_one_made']:.2f}"
        return (
            f"{row['mean_distance']:22.2f} | {row['within_one']:16.2f} | "
            f"{row['made_sequence']:17.2f} | {of_made}"
        )

    lines.append(f"model's own            | ground truth | {tail(report['own_timing'])}")
    for fraction, row in report["told"].items():
        lines.append(f"when={fraction:<18} | {row['bin']:12d} | {tail(row)}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=None, help="default: the shipped model")
    parser.add_argument("--data", type=Path, default=Path("data/synthetic"))
    parser.add_argument("--split", default="val")
    parser.add_argument("--clips", type=int, default=100)
    parser.add_argument("--fractions", type=float, nargs="+", default=[0.15, 0.5, 0.85])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=None, help="also write the report as JSON")
    args = parser.parse_args(argv)
    pipe = Both2HandsPipeline.from_pretrained(args.checkpoint)
    report = check_when(pipe, args.data, args.split, args.clips, args.fractions, args.seed)
    report["provenance"] = provenance(model=args.checkpoint or DEFAULT_MODEL_PATH, data=args.data)
    print(format_report(report))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(report, indent=1) + "\n")
        print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
