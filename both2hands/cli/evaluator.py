"""``both2hands evaluator``: the evaluator networks used by ``evaluate``."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(commands: argparse._SubParsersAction) -> None:
    """Add the ``evaluator`` command group to ``commands``."""
    evaluator = commands.add_parser("evaluator", help="the evaluator networks used by `evaluate`")
    evaluator_commands = evaluator.add_subparsers(
        dest="evaluator_command", metavar="EVALUATOR_COMMAND", required=True
    )
    evaluator_train = evaluator_commands.add_parser(
        "train", help="train an evaluator on a synthetic dataset"
    )
    evaluator_train.add_argument(
        "--data", type=Path, required=True, help="synthetic dataset folder"
    )
    evaluator_train.add_argument(
        "--out", type=Path, required=True, help="evaluator folder to write"
    )
    evaluator_train.add_argument("--quiet", action="store_true", help="no progress bar")
    evaluator_train.set_defaults(handler=run_train)


def run_train(args: argparse.Namespace) -> None:
    from both2hands.evaluation.training import train_evaluator

    train_evaluator(args.data, args.out, show_progress=not args.quiet)
    print(f"evaluator folder: {args.out}")
