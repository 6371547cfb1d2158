"""The ``bilateral`` command line: ``train``, ``predict`` and ``evaluate``. The only parser here.

Bad input ends with one line ``bilateral COMMAND: error: ...`` and exit status 2, never a
traceback.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Sequence
from pathlib import Path

from bilateral import __version__
from both2hands.cli import OneLineArgumentParser, parse_arguments
from both2hands.cli.common import CommandError
from both2hands.cli.limits import MAX_SAMPLES, check_count, check_seed

EXIT_USAGE = 2


def _cmd_train(args: argparse.Namespace) -> None:
    from dataclasses import replace

    from bilateral.config import load_bilateral_train_config
    from bilateral.training import train

    config = load_bilateral_train_config(args.config)
    if args.output_dir is not None:
        config = replace(config, output_dir=str(args.output_dir))
    model = train(config, resume=not args.no_resume, show_progress=not args.quiet)
    print(f"wrote {model}")


def _cmd_predict(args: argparse.Namespace) -> None:
    from bilateral.checkpoint import load_bilateral_model
    from both2hands.batch import sample_paths
    from both2hands.cli.outputs import check_output_paths
    from both2hands.files import staged_writes
    from both2hands.motion import load_motion, save_amass

    if args.out.suffix != ".npz":
        raise CommandError(
            f"--out {args.out}: the output is an AMASS .npz; use a name ending in .npz."
        )
    check_count(args.num_samples, "--num-samples", high=MAX_SAMPLES)
    check_seed(args.seed)
    targets = sample_paths(args.out, args.num_samples)
    check_output_paths(("--out", path) for path in targets)
    motion = load_motion(args.body)
    if motion.num_frames < 2:
        raise CommandError(f"--body {args.body}: has {motion.num_frames} frame; need at least 2.")
    model = load_bilateral_model(args.checkpoint)
    poses = model.hand_poses(motion, num_samples=args.num_samples, seed=args.seed)
    with staged_writes(targets) as temporaries:  # all samples or none
        for temporary, hands in zip(temporaries, poses, strict=True):
            save_amass(temporary, motion.with_hands(hands))
    for path in targets:
        print(f"wrote {path}")


def _cmd_evaluate(args: argparse.Namespace) -> None:
    from bilateral.metrics import evaluate_model, format_results
    from both2hands.files import atomic_write

    check_count(args.replications, "--replications")
    check_count(args.max_clips, "--max-clips")
    check_seed(args.seed)
    if not (Path(args.data) / "manifest.json").is_file():
        raise CommandError(
            f"--data {args.data}: not a synthetic dataset folder (no manifest.json)."
        )
    results = evaluate_model(
        args.checkpoint,
        args.data,
        split=args.split,
        replications=args.replications,
        max_clips=args.max_clips,
        evaluator_dir=args.evaluator,
        seed=args.seed,
    )
    print(format_results(results))
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_write(args.out) as handle:
            handle.write((json.dumps(results, indent=2) + "\n").encode())
        print(f"wrote {args.out}")


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``bilateral`` command."""
    parser = OneLineArgumentParser(
        prog="bilateral",
        description="Bilateral hand disentanglement (Qi et al., CVPR 2023): hands from upper-body motion.",
    )
    parser.add_argument("--version", action="version", version=f"bilateral {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND")

    train = commands.add_parser("train", help="train stage one, then stage two (PSS)")
    train.add_argument("--config", required=True, type=Path, help="YAML recipe")
    train.add_argument("--output-dir", type=Path, help="run folder (default: the config's)")
    train.add_argument("--no-resume", action="store_true", help="ignore a saved state")
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(handler=_cmd_train)

    predict = commands.add_parser("predict", help="hands for a body motion (AMASS in, AMASS out)")
    predict.add_argument("--body", required=True, help="AMASS .npz, FILE.p#INDEX or DIR#INDEX")
    predict.add_argument(
        "--out", required=True, type=Path, help="output .npz (K samples: NAME_000.npz, ...)"
    )
    predict.add_argument("--num-samples", type=int, default=1, help="samples (default 1)")
    predict.add_argument("--checkpoint", help="model folder (default: the shipped model)")
    predict.add_argument("--seed", type=int, default=0, help="sampling seed (default 0)")
    predict.set_defaults(handler=_cmd_predict)

    evaluate = commands.add_parser(
        "evaluate",
        help="L2, FHD, MPJRE and Diversity on a split, with windowed FHD, per-frame Diversity "
        "and motion over time",
    )
    evaluate.add_argument("--checkpoint", help="model folder (default: the shipped model)")
    evaluate.add_argument("--data", required=True, help="synthetic dataset folder")
    evaluate.add_argument("--split", default="test", help="evaluated split (default test)")
    evaluate.add_argument("--replications", type=int, default=3, help="repetitions (default 3)")
    evaluate.add_argument("--max-clips", type=int, help="only the split's first clips")
    evaluate.add_argument("--evaluator", help="FHD evaluator folder (default: shipped)")
    evaluate.add_argument("--seed", type=int, default=0)
    evaluate.add_argument("--out", type=Path, help="write the results as JSON here")
    evaluate.set_defaults(handler=_cmd_evaluate)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (0 success, 2 bad input)."""
    parser = build_parser()
    args = parse_arguments(parser, argv)
    if isinstance(args, int):
        return args
    if args.command is None:
        parser.print_help()
        return 0
    try:
        args.handler(args)
    except (CommandError, FileNotFoundError, ValueError, OSError, KeyError) as error:
        message = error.args[0] if isinstance(error, KeyError) and error.args else error
        print(f"bilateral {args.command}: error: {message}", file=sys.stderr)
        return EXIT_USAGE
    return 0


if __name__ == "__main__":
    sys.exit(main())
