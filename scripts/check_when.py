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
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from both2hands.config import HAND_NAMES
from both2hands.evaluation.gate import gesture_requests
from both2hands.evaluation.provenance import provenance
from both2hands.models.denoiser import activity_bins
from both2hands.motion.synthetic.store import read_split
from both2hands.pipeline import DEFAULT_MODEL_PATH, Both2HandsPipeline


def hand_bin(hand_pose: np.ndarray, hand: int, bins: int) -> int:
    """Return the activity bin of one hand of ``hand_pose`` ``(frames, 30, 3)`` (axis-angle)."""
    rotations = torch.as_tensor(np.asarray(hand_pose, dtype=np.float32)).reshape(1, -1, 30, 3)
    return int(activity_bins(rotations, bins)[0, hand])


def _summary(measured: list[int], wanted: list[int]) -> dict:
    distance = np.abs(np.asarray(measured) - np.asarray(wanted))
    return {
        "hands": len(measured),
        "mean_distance": round(float(distance.mean()), 3),
        "within_one": round(float((distance <= 1).mean()), 3),
        "measured_bins": [int(b) for b in measured],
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

    def measured(fraction: float | None) -> list[int]:
        """The activity bin of every request's hand, generated told ``fraction`` (None: not
        told), one batched call per hand."""
        found = [0] * len(requests)
        for hand, name in enumerate(HAND_NAMES):
            mine = [k for k, r in enumerate(requests) if r.hand == hand]
            if not mine:
                continue
            when = None if fraction is None else {name: fraction}
            results = pipe(
                text=[texts[k] for k in mine], body=[bodies[k] for k in mine], seed=seed, when=when
            )
            for k, result in zip(mine, results, strict=True):
                found[k] = hand_bin(result.hand_pose[0], hand, bins)
        return found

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
        "timing                  | wanted tenth | mean distance (tenths) | within one tenth",
    ]
    own = report["own_timing"]
    lines.append(
        f"model's own            | ground truth | {own['mean_distance']:22.2f} | "
        f"{own['within_one']:.2f}"
    )
    for fraction, row in report["told"].items():
        lines.append(
            f"when={fraction:<18} | {row['bin']:12d} | {row['mean_distance']:22.2f} | "
            f"{row['within_one']:.2f}"
        )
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
