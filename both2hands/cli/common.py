"""What the commands share: the one-line error, the argument parser that prints one line, and
options used by more than one command."""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path
from typing import NoReturn

from both2hands.config import PRECISIONS

EXIT_USAGE = 2
SAMPLERS = ("ddpm", "ddim", "dpm")


class CommandError(Exception):
    """A user-facing failure: printed as one line, exit status 2."""


class OneLineArgumentParser(argparse.ArgumentParser):
    """An ``ArgumentParser`` whose usage errors are one line on stderr (exit status 2), naming
    the flag and what was expected, without the usage block."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def parse_arguments(parser: argparse.ArgumentParser, argv: Sequence[str] | None):
    """Return ``parser.parse_args(argv)``, or the exit status where it exits (``--help``,
    ``--version``: 0; a usage error: 2, its line already printed)."""
    try:
        return parser.parse_args(argv)
    except SystemExit as exit:
        return int(exit.code or 0)


def add_precision(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--precision",
        choices=PRECISIONS,
        default="float32",
        help="the denoisers' arithmetic: bfloat16 autocast is faster on CPUs with bfloat16 "
        "instructions and on GPUs, with slightly different results (default float32)",
    )


def add_timing_temperature(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--timing-temperature",
        type=float,
        default=None,
        help="for a model with timing bins (the shipped one): 0 gives each hand its most likely "
        "timing, 1 draws it from the model's timing head, so that seeds vary when the hands "
        "move (default: the model's own setting, 0 for the shipped model)",
    )


def add_when(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--when",
        action="append",
        default=None,
        metavar="HAND=FRACTION",
        help="for a model with timing bins (the shipped one): when a hand moves, as a fraction "
        "of the clip, e.g. --when right=0.2 (early) or --when left=0.5 --when right=0.8; a hand "
        "not named is timed by the model",
    )


def add_checkpoint(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--checkpoint", type=Path, default=None, help="model folder (default: the shipped model)"
    )


def resolve_device(name: str) -> str:
    """``auto`` → ``cuda`` where there is one, else ``cpu``; ``cuda`` without one is refused."""
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise CommandError("--device cuda: no CUDA device is available; use --device cpu or auto.")
    return name


def write_json(path: Path, content: dict) -> None:
    """Write ``content`` as indented JSON, atomically (the file is complete or absent)."""
    import json

    from both2hands.files import atomic_write

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as file:
        file.write((json.dumps(content, indent=2) + "\n").encode())


def add_smplh_model(parser: argparse.ArgumentParser) -> None:
    """Add ``--smplh-model`` and ``--gender``: the SMPL-H body mesh of a ``--gltf`` output."""
    parser.add_argument(
        "--smplh-model",
        type=Path,
        default=None,
        help="your AMASS-style SMPL-H model.npz (or a folder of SMPLH_{GENDER}.npz): the --gltf "
        "file then holds the skinned body mesh and that model's skeleton, shaped by the "
        "motion's betas (docs/formats.md)",
    )
    parser.add_argument(
        "--gender",
        choices=("neutral", "male", "female"),
        default=None,
        help="which model of a --smplh-model folder (default neutral)",
    )


def check_smplh_model(args: argparse.Namespace) -> None:
    """Refuse ``--smplh-model`` without ``--gltf`` and ``--gender`` without ``--smplh-model``."""
    if args.smplh_model is not None and args.gltf is None:
        raise CommandError(
            f"--smplh-model {args.smplh_model} gives the body mesh of a glTF output; add "
            "--gltf FILE.glb."
        )
    if args.gender is not None and args.smplh_model is None:
        raise CommandError("--gender picks the model of --smplh-model; add --smplh-model.")


def smplh_mesh(args: argparse.Namespace, betas):
    """Return the ``SmplhMesh`` of ``--smplh-model`` for ``betas`` (a motion's, or ``None`` for
    the model's mean shape), or ``None`` without the option."""
    if args.smplh_model is None:
        return None
    from both2hands.motion.gltf_mesh import SmplhMesh

    try:
        return SmplhMesh.from_file(args.smplh_model, args.gender or "neutral", betas)
    except (FileNotFoundError, ValueError) as error:
        raise CommandError(f"--smplh-model: {error}") from None
