"""``both2hands train``: train a BOTH2Hands model (both stages), resumably."""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from both2hands.cli.common import CommandError


def register(commands: argparse._SubParsersAction) -> None:
    """Add the ``train`` command to ``commands``."""
    train = commands.add_parser(
        "train",
        help="train a BOTH2Hands model (both stages); resumes an interrupted run",
        description="Runs on one CPU/GPU as is; for several processes use `torchrun --standalone "
        "--nproc_per_node N -m both2hands train ...` or `accelerate launch -m both2hands train ...`.",
    )
    train.add_argument(
        "--config",
        required=True,
        type=Path,
        help="training recipe (YAML), e.g. configs/both2hands/default.yaml",
    )
    train.add_argument(
        "--output-dir",
        type=Path,
        default=None,
        help="run folder (default: the config's output_dir)",
    )
    train.add_argument(
        "--no-resume",
        action="store_true",
        help="start afresh even if the run folder has a saved state",
    )
    train.add_argument(
        "--stop-after",
        type=int,
        default=None,
        help="stop (resumably, with the state saved) once this many steps are done in total, "
        "e.g. the stage-1 steps to branch off stage-2 variants",
    )
    train.add_argument(
        "--init-from",
        type=Path,
        default=None,
        metavar="RUN",
        help="start stage 2 from the stage-1 state of the run folder RUN (saved with --stop-after "
        "its stage-1 steps, or any later step: a finished run holds its stage 1 too); the "
        "recipe's stage-1 settings must equal RUN's, only the blender, "
        "its loss, the stage-2 settings, sampling defaults, output and logging may differ. "
        "A run folder that holds a saved state resumes instead",
    )
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(handler=run)


def run(args: argparse.Namespace) -> None:
    from both2hands.training import load_train_config, train

    if args.stop_after is not None and args.stop_after < 1:
        raise CommandError(f"--stop-after must be a positive step count, got {args.stop_after}.")
    config = load_train_config(args.config)
    if args.output_dir is not None:
        config = replace(config, output_dir=str(args.output_dir))
    model = train(
        config,
        resume=not args.no_resume,
        show_progress=not args.quiet,
        stop_after=args.stop_after,
        init_from=args.init_from,
    )
    print(f"model folder: {model}")
