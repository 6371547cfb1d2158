"""``both2hands generate --body DIR_OR_GLOB --out OUT_DIR``: hands for a whole dataset.

``generate`` hands its arguments here when ``--body`` is a folder or a glob
(``both2hands.batch.generate_dataset`` does the work). Exit status 0 when every file is done or
was already complete, 1 when any file failed (each is named in the summary), 2 for bad arguments.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from both2hands.cli.common import CommandError, resolve_device

EXIT_FAILED_FILES = 1
FILES_PER_BATCH = 16


def add_options(generate: argparse.ArgumentParser) -> None:
    """Add the options of the folder / glob form to the ``generate`` parser."""
    batch = generate.add_argument_group(
        "a whole dataset (--body DIR_OR_GLOB --out OUT_DIR; see docs/batch.md)"
    )
    batch.add_argument(
        "--texts",
        type=Path,
        default=None,
        help='JSON lines {"path": "rel/path.npz", "text": "..."}: a text per body file '
        "(files it does not name get --text, or body-only hands)",
    )
    batch.add_argument(
        "--format",
        choices=("npz", "bvh"),
        default=None,
        help="output format (default: the input's; bvh for an .npz input: an SMPL-H BVH)",
    )
    batch.add_argument(
        "--files-per-batch",
        type=int,
        default=None,
        help=f"body files sampled together (default {FILES_PER_BATCH}); results are reproducible "
        "for the same value, on any number of processes",
    )


def is_batch(args: argparse.Namespace) -> bool:
    """Return whether ``--body`` names a folder or a glob of body files (not one file)."""
    from both2hands.batch import names_dataset

    batch = args.body is not None and names_dataset(args.body)
    if not batch:
        for flag, value in (
            ("--texts", args.texts),
            ("--format", args.format),
            ("--files-per-batch", args.files_per_batch),
        ):
            if value is not None:
                raise CommandError(f"{flag} is for a folder or glob --body (docs/batch.md).")
    return batch


def _check_args(args: argparse.Namespace) -> None:
    from both2hands.cli.limits import (
        MAX_SAMPLES,
        check_count,
        check_guidance_option,
        check_seed,
        check_text_option,
        check_timing_temperature_option,
        when_option,
    )

    single_file = ("--render", "--bvh", "--gltf", "--frames")
    for flag in single_file:
        if getattr(args, flag.removeprefix("--"), None) is not None:
            raise CommandError(
                f"{flag} is for one body file; with a folder or glob --body, use --format bvh "
                "for BVH files, or preview single outputs with both2hands render."
            )
    if args.out.suffix.lower() in (".npz", ".bvh") or args.out.is_file():
        raise CommandError(
            f"--out {args.out}: with a folder or glob --body, --out is the output folder."
        )
    check_text_option(args.text)
    if args.text is not None and not args.text.strip():
        raise CommandError("--text is empty; describe the hands, e.g. --text 'make a fist'.")
    check_guidance_option(args.guidance)
    check_timing_temperature_option(args.timing_temperature)
    args.when = when_option(args.when)
    check_seed(args.seed)
    check_count(args.steps, "--steps")
    check_count(args.num_samples, "--num-samples", high=MAX_SAMPLES)
    check_count(args.files_per_batch, "--files-per-batch")
    if args.body_branch_checkpoint is not None and args.body_branch == "diffusion":
        raise CommandError(
            "--body-branch-checkpoint is for a plug-in body branch; add --body-branch bilateral."
        )


def run(args: argparse.Namespace) -> int:
    """Generate hands for every body file; print the summary; return the exit status."""
    from accelerate import PartialState

    from both2hands.batch import generate_dataset, read_texts
    from both2hands.pipeline import Both2HandsPipeline

    _check_args(args)
    texts = None if args.texts is None else read_texts(args.texts)
    device = resolve_device(args.device)
    state = PartialState(cpu=device == "cpu")
    pipe = Both2HandsPipeline.from_pretrained(
        args.checkpoint,
        device=state.device if device != "cpu" else "cpu",
        text_encoder_checkpoint=args.text_encoder_checkpoint,
    )
    body_branch = args.body_branch
    if body_branch != "diffusion":
        body_branch = pipe.body_branch(body_branch, args.body_branch_checkpoint)
    summary = generate_dataset(
        pipe,
        args.body,
        args.out,
        text=args.text,
        texts=texts,
        seed=args.seed,
        num_samples=args.num_samples,
        output_format=args.format,
        files_per_batch=args.files_per_batch or FILES_PER_BATCH,
        up_axis=args.up_axis,
        rig_map=getattr(args, "rig_map", None),
        sampler=args.sampler,
        num_steps=args.steps,
        guidance=args.guidance,
        body_branch=body_branch,
        precision=args.precision,
        show_progress=not args.quiet,
        timing_temperature=args.timing_temperature,
        when=args.when,
    )
    if state.is_main_process:
        for line in summary.lines():
            print(line)
    return EXIT_FAILED_FILES if summary.failed else 0
