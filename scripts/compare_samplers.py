"""Compare samplers of a model on the protocol's own metrics: quality and time per replication.

For each sampler (default: DDPM-1000, DDIM-50, DPM-Solver++-20 and -10) runs ``run_protocol``
on the first ``--clips`` clips of ``--split`` (default ``val``: samplers are a choice, made on
validation), ``--replications`` times, without
MultiModality, and prints one line per sampler: the blended output's R-precision top-3, FID and
gesture accuracy, the text branch's top-3, and the seconds per replication (generation and
scoring of all rows). DDPM runs on the first ``--ddpm-clips`` clips, ``--ddpm-replications``
times only (its 1000 steps cost 50 times DPM-Solver++'s 20); the other samplers are then also
run that way, so that every sampler has a line on DDPM's clips. Every sampler sees the same texts and initial noise (same
seed); FID on a few dozen clips is biased upwards (compare samplers, not the paper). The last
lines give each sampler's relative difference from DDPM on DDPM's clips. The wrong-text control
row is left out unless ``--wrong-text`` (it would double the sampling).

Usage: python scripts/compare_samplers.py [--checkpoint DIR] [--data DIR] [--evaluator DIR]
    [--split val] [--clips 64] [--replications 1] [--ddpm-clips 32] [--ddpm-replications 1]
    [--samplers ddpm-1000,ddim-50,dpm-20,dpm-10] [--wrong-text] [--out runs/eval/compare_samplers.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import torch

from both2hands.evaluation import ProtocolConfig, run_protocol
from both2hands.pipeline import DEFAULT_MODEL_PATH

ROOT = Path(__file__).resolve().parents[1]


def _parse_sampler(spec: str) -> tuple[str, int]:
    name, _, steps = spec.partition("-")
    if name not in ("ddpm", "ddim", "dpm") or not steps.isdigit():
        raise argparse.ArgumentTypeError(f"{spec!r}: expected NAME-STEPS, e.g. dpm-20.")
    return name, int(steps)


def _measure(
    args: argparse.Namespace, sampler: str, steps: int, clips: int, replications: int
) -> dict:
    config = ProtocolConfig(
        split=args.split,
        max_clips=clips,
        replications=replications,
        mm_replications=0,
        wrong_text=args.wrong_text,
        sampler=sampler,
        num_steps=steps,
    )
    result = run_protocol(args.checkpoint, args.data, args.evaluator, config=config, log=None)
    seconds = result.info["replication_seconds"]
    return {
        "sampler": sampler,
        "num_steps": steps,
        "clips": result.info["clips"],
        "replications": replications,
        "seconds_per_replication": sum(seconds) / len(seconds),
        "rows": result.rows,
        "provenance": result.info["provenance"],
    }


def _line(entry: dict) -> str:
    blended, text = entry["rows"]["both2hands"], entry["rows"]["text_branch"]
    seconds = entry["seconds_per_replication"]
    return (
        f"{entry['sampler'] + '-' + str(entry['num_steps']):<10s} {entry['clips']:4d} clips  "
        f"R@3 {blended['r_precision_top3']['mean']:.3f}  FID {blended['fid']['mean']:.3f}  "
        f"gesture {blended['gesture_accuracy']['mean']:.3f}  "
        f"(text branch R@3 {text['r_precision_top3']['mean']:.3f})  "
        f"{seconds:7.1f} s/replication ({seconds / entry['clips']:.2f} s/clip)"
    )


_QUALITY = ("r_precision_top3", "fid", "gesture_accuracy")


def _relative(entry: dict, reference: dict) -> dict[str, float]:
    """Return ``(sampler − DDPM) / DDPM`` of the blended output's quality metrics."""
    ours, theirs = entry["rows"]["both2hands"], reference["rows"]["both2hands"]
    return {
        metric: (ours[metric]["mean"] - theirs[metric]["mean"]) / abs(theirs[metric]["mean"])
        for metric in _QUALITY
    }


def _relative_line(entry: dict) -> str:
    relative = entry["relative_to_ddpm"]
    figures = "  ".join(f"{metric} {relative[metric]:+.1%}" for metric in _QUALITY)
    worst = max(abs(value) for value in relative.values())
    return (
        f"{entry['sampler'] + '-' + str(entry['num_steps']):<10s} {figures}  (largest {worst:.1%})"
    )


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=DEFAULT_MODEL_PATH)
    parser.add_argument("--data", type=Path, default=ROOT / "data" / "synthetic")
    parser.add_argument("--evaluator", type=Path, default=None, help="default: the shipped one")
    parser.add_argument("--split", default="val")
    parser.add_argument("--clips", type=int, default=64)
    parser.add_argument("--ddpm-clips", type=int, default=32)
    parser.add_argument("--replications", type=int, default=1)
    parser.add_argument("--ddpm-replications", type=int, default=1)
    parser.add_argument(
        "--samplers",
        type=lambda text: [_parse_sampler(spec) for spec in text.split(",")],
        default="ddpm-1000,ddim-50,dpm-20,dpm-10",
    )
    parser.add_argument(
        "--wrong-text",
        action="store_true",
        help="also score the wrong-text control row (a second sampling run per replication)",
    )
    parser.add_argument(
        "--out", type=Path, default=ROOT / "runs" / "eval" / "compare_samplers.json"
    )
    args = parser.parse_args(argv)

    print(f"{torch.get_num_threads()} threads; quality of the blended output unless stated")
    entries = []
    ddpm = (args.ddpm_clips, args.ddpm_replications)
    for sampler, steps in args.samplers:
        clips, replications = ddpm if sampler == "ddpm" else (args.clips, args.replications)
        entries.append(_measure(args, sampler, steps, clips, replications))
        fewer = (clips, replications) != (args.clips, args.replications)
        print(_line(entries[-1]) + ("  [DDPM: fewer clips or replications]" if fewer else ""))
    if any(s == "ddpm" for s, _ in args.samplers) and ddpm != (args.clips, args.replications):
        print(f"on DDPM's {args.ddpm_clips} clips, {args.ddpm_replications} replication(s):")
        for sampler, steps in args.samplers:
            if sampler != "ddpm":
                entries.append(_measure(args, sampler, steps, *ddpm))
                print(_line(entries[-1]))
    reference = next((e for e in entries if e["sampler"] == "ddpm"), None)
    if reference is not None:
        print("against DDPM on its clips (blended output; relative difference, DDPM = 0):")
        for entry in entries:
            same = (entry["clips"], entry["replications"]) == (
                reference["clips"],
                reference["replications"],
            )
            if entry is not reference and same:
                entry["relative_to_ddpm"] = _relative(entry, reference)
                print(_relative_line(entry))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    document = {
        "checkpoint": str(args.checkpoint),
        "data": str(args.data),
        "split": args.split,
        "threads": torch.get_num_threads(),
        "samplers": entries,
    }
    args.out.write_text(json.dumps(document, indent=2) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
