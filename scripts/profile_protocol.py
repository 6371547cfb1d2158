"""Profile one replication of the evaluation protocol (cProfile) and print where its time goes.

Runs ``run_protocol`` on a checkpoint with one replication (by default without MultiModality) and
prints the protocol's table, its timings and the functions with the most cumulative time. The
figures in docs/evaluation.md ("Where the time goes") come from:

    python scripts/profile_protocol.py --sampler dpm --num-steps 10

Usage: python scripts/profile_protocol.py [--checkpoint DIR] [--data data/synthetic]
       [--evaluator DIR] [--split test] [--max-clips N] [--sampler dpm] [--num-steps N]
       [--precision float32|bfloat16] [--multimodality [--mm-conditions 100] [--mm-samples 30]]
       [--top 30]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
from pathlib import Path

from both2hands.config import PRECISIONS
from both2hands.evaluation import ProtocolConfig, run_protocol
from both2hands.pipeline import DEFAULT_MODEL_PATH


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=DEFAULT_MODEL_PATH)
    parser.add_argument("--data", type=Path, default=Path("data/synthetic"))
    parser.add_argument("--evaluator", type=Path, default=None, help="default: the shipped one")
    parser.add_argument("--split", default="test")
    parser.add_argument("--max-clips", type=int, default=None)
    parser.add_argument("--sampler", default="dpm")
    parser.add_argument("--num-steps", type=int, default=10)
    parser.add_argument("--precision", choices=PRECISIONS, default="float32")
    parser.add_argument(
        "--multimodality", action="store_true", help="also measure MultiModality (100 × 30)"
    )
    parser.add_argument(
        "--mm-conditions", type=int, default=None, help="MultiModality's conditions (default 100)"
    )
    parser.add_argument(
        "--mm-samples", type=int, default=None, help="MultiModality's samples (default 30)"
    )
    parser.add_argument("--top", type=int, default=30, help="functions to print")
    args = parser.parse_args(argv)
    config = ProtocolConfig(
        split=args.split,
        max_clips=args.max_clips,
        replications=1,
        mm_replications=1 if args.multimodality else 0,
        sampler=args.sampler,
        num_steps=args.num_steps,
        precision=args.precision,
        **{
            key: value
            for key, value in (
                ("mm_conditions", args.mm_conditions),
                ("mm_samples", args.mm_samples),
            )
            if value is not None
        },
    )
    profiler = cProfile.Profile()
    result = profiler.runcall(
        run_protocol, args.checkpoint, args.data, args.evaluator, config=config
    )
    print(
        f"seconds: {result.info['seconds']} (set-up {result.info['setup_seconds']}, "
        f"replication {result.info['replication_seconds'][0]}), threads {result.info['threads']}"
    )
    text = io.StringIO()
    pstats.Stats(profiler, stream=text).sort_stats("cumulative").print_stats(args.top)
    print(text.getvalue())


if __name__ == "__main__":
    main()
