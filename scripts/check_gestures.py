"""Measure a model's gesture gate (default: the shipped model): is each hand's request met?

Does each hand do what its text asks, and move like a hand while it does? A thin wrapper of ``both2hands.evaluation.gate`` (the same as ``both2hands evaluate --gate``);
see that module for what is scored. Prints per split the breakdowns, a table of the model's row,
its wrong-text control and the reference rows (real, static template, snapped) beside the chance
levels, and the gate and shape-only figures; ``--out`` writes all of it, request by request.

Usage: python scripts/check_gestures.py [--checkpoint DIR] [--data data/synthetic] [--max-clips 150]
       [--sampler dpm] [--steps N] [--guidance S] [--precision float32|bfloat16] [--seed 0]
       [--body-branch diffusion|bilateral|none] [--out gate.json]

``--body-branch none`` generates from the text alone, projected onto each clip's body (no
blending): a diagnosis of the text branch, not the gate.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from both2hands import Both2HandsPipeline
from both2hands.config import PRECISIONS
from both2hands.diffusion import SAMPLERS
from both2hands.evaluation.gate import format_gate, run_gate


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=None)
    parser.add_argument("--data", type=Path, default=Path("data/synthetic"))
    parser.add_argument("--max-clips", type=int, default=150)
    parser.add_argument("--sampler", choices=SAMPLERS, default="dpm")
    parser.add_argument("--steps", type=int, default=None, help="default: the sampler's")
    parser.add_argument(
        "--body", default=None, help="body of the novel prompts (examples/body.npz)"
    )
    parser.add_argument("--guidance", type=float, default=None, help="default: the model's")
    parser.add_argument("--precision", choices=PRECISIONS, default="float32")
    parser.add_argument("--seed", type=int, default=0, help="the sampling noise (the gate: 0)")
    parser.add_argument(
        "--body-branch", default="diffusion", help="diffusion (default), bilateral, or none"
    )
    parser.add_argument("--out", type=Path, default=None, help="also write the figures as JSON")
    args = parser.parse_args(argv)
    pipe = Both2HandsPipeline.from_pretrained(args.checkpoint)
    report = run_gate(
        pipe,
        args.data,
        max_clips=args.max_clips,
        novel_body=args.body,
        seed=args.seed,
        sampler=args.sampler,
        num_steps=args.steps,
        guidance=args.guidance,
        precision=args.precision,
        body_branch=None if args.body_branch == "none" else args.body_branch,
    )
    print(format_gate(report))
    if args.out is not None:
        args.out.write_text(json.dumps(report.to_dict(), indent=2) + "\n")


if __name__ == "__main__":
    main()
