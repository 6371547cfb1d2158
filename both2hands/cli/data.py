"""``both2hands data``: dataset tools (``data synth`` writes the synthetic benchmark)."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(commands: argparse._SubParsersAction) -> None:
    """Add the ``data`` command group to ``commands``."""
    data = commands.add_parser("data", help="dataset tools")
    data_commands = data.add_subparsers(dest="data_command", metavar="DATA_COMMAND", required=True)
    synth = data_commands.add_parser(
        "synth", help="write the synthetic paired text/body/hands benchmark"
    )
    synth.add_argument("--out", required=True, type=Path, help="dataset folder to create")
    synth.add_argument("--clips", type=int, default=2000, help="number of clips (default 2000)")
    synth.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    synth.add_argument("--quiet", action="store_true", help="no progress bar")
    synth.set_defaults(handler=run_synth)


def run_synth(args: argparse.Namespace) -> None:
    from both2hands.motion.synthetic import write_dataset

    manifest = write_dataset(
        args.out, num_clips=args.clips, seed=args.seed, show_progress=not args.quiet
    )
    print(f"wrote {manifest}")
