"""The ``both2hands`` command line. The only package that parses arguments.

Each command is one module here with ``register(commands)``, which adds its parser, beside the
handler that parser calls; the handlers are thin and import the library lazily, so that
``both2hands --help`` stays fast.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence

from both2hands import __version__
from both2hands.cli import app, data, evaluate, evaluator, generate, render, train
from both2hands.cli.common import (
    EXIT_USAGE,
    CommandError,
    OneLineArgumentParser,
    parse_arguments,
)

__all__ = ["EXIT_USAGE", "CommandError", "OneLineArgumentParser", "build_parser", "main"]

COMMANDS = (generate, render, train, evaluate, evaluator, data, app)


def build_parser() -> OneLineArgumentParser:
    """Return the argument parser of the ``both2hands`` command."""
    parser = OneLineArgumentParser(
        prog="both2hands", description="Generate 3D two-hand motion from text and/or body motion."
    )
    parser.add_argument("--version", action="version", version=f"both2hands {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in COMMANDS:
        command.register(commands)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (0 success, 2 bad input, or the handler's
    own: 1 when ``generate`` on a folder had files that failed)."""
    import subprocess

    args = parse_arguments(build_parser(), argv)
    if isinstance(args, int):
        return args
    try:
        status = args.handler(args)
    except (
        CommandError,
        FileNotFoundError,
        ValueError,
        OSError,
        subprocess.CalledProcessError,
    ) as error:
        print(f"both2hands {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    return status or 0


if __name__ == "__main__":
    sys.exit(main())
