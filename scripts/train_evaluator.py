"""Train the evaluator shipped with the package and install it in both2hands/assets/evaluator.

Reads the default synthetic benchmark (``data/synthetic``: ``both2hands data synth --out
data/synthetic --clips 4000 --seed 0``), trains with the default ``EvaluatorConfig`` and
``EvaluatorTrainingConfig`` and prints the ground-truth R-precision on the test splits, which is
also stored in the folder's ``config.json``. See docs/evaluation.md for the time it takes.

Usage: python scripts/train_evaluator.py [--data data/synthetic] [--out DIR]
    [--steps 2000] [--autoencoder-steps 1500]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from both2hands.evaluation import (
    DEFAULT_EVALUATOR_PATH,
    EvaluatorTrainingConfig,
    train_evaluator,
)

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> None:
    defaults = EvaluatorTrainingConfig()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=ROOT / "data" / "synthetic")
    parser.add_argument("--out", type=Path, default=DEFAULT_EVALUATOR_PATH)
    parser.add_argument("--steps", type=int, default=defaults.steps, help="contrastive steps")
    parser.add_argument(
        "--autoencoder-steps",
        type=int,
        default=defaults.autoencoder_steps,
        help="hand autoencoder steps",
    )
    args = parser.parse_args(argv)
    training = replace(defaults, steps=args.steps, autoencoder_steps=args.autoencoder_steps)
    train_evaluator(args.data, args.out, training=training)
    print(f"installed the evaluator in {args.out}")


if __name__ == "__main__":
    main()
