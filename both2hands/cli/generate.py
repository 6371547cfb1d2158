"""``both2hands generate``: two-hand motion for a text and/or a body motion."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path

from both2hands.cli import generate_batch
from both2hands.cli.common import (
    SAMPLERS,
    CommandError,
    add_checkpoint,
    add_precision,
    add_smplh_model,
    add_timing_temperature,
    add_when,
    check_smplh_model,
    resolve_device,
    smplh_mesh,
)
from both2hands.cli.outputs import check_output_paths


def register(commands: argparse._SubParsersAction) -> None:
    """Add the ``generate`` command to ``commands``."""
    generate = commands.add_parser(
        "generate",
        help="generate two-hand motion for a text and/or a body motion",
        description="Writes the body file's AMASS layout with generated hands in poses[:, 66:156]; "
        "every other key of the input is kept. Without --body, the hands are generated on a still "
        "neutral body of --frames frames.",
    )
    generate.add_argument("--text", default=None, help='what the hands do, e.g. "make a fist"')
    generate.add_argument(
        "--body",
        default=None,
        help="AMASS SMPL+H .npz, a .bvh (Mixamo, CMU, SMPL-H or --rig-map naming: "
        "docs/formats.md), or FILE.p#INDEX / DATASET_FOLDER#INDEX; or a folder or glob of "
        ".npz files (a whole dataset, --out then a folder: docs/batch.md)",
    )
    generate.add_argument(
        "--up-axis",
        choices=("auto", "y", "z"),
        default="auto",
        help="the body file's up axis (default auto: read from the body; AMASS files are "
        "usually Z-up); the output keeps the file's own frame",
    )
    generate.add_argument(
        "--out",
        required=True,
        type=Path,
        help="output .npz, or .bvh when --body is a .bvh: that file with only its finger "
        "channels generated (K samples: NAME_000.npz, ...)",
    )
    add_checkpoint(generate)
    generate.add_argument(
        "--sampler",
        choices=SAMPLERS,
        default="dpm",
        help="default dpm (DPM-Solver++)",
    )
    generate.add_argument(
        "--steps",
        type=int,
        default=None,
        help="sampler steps (default: ddpm 1000, ddim 50, dpm 20)",
    )
    generate.add_argument(
        "--guidance",
        type=float,
        default=None,
        help="text guidance scale (1: none, the paper; default: the model's own)",
    )
    generate.add_argument(
        "--num-samples", type=int, default=1, help="samples to generate (default 1)"
    )
    generate.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    generate.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")
    add_precision(generate)
    add_timing_temperature(generate)
    add_when(generate)
    generate.add_argument(
        "--frames",
        type=int,
        default=None,
        help="length of a text-only result (default: one window)",
    )
    generate.add_argument(
        "--render", type=Path, default=None, help="also write a preview: .gif, .mp4 or .png"
    )
    generate.add_argument(
        "--bvh", type=Path, default=None, help="also write the first sample as BVH"
    )
    generate.add_argument(
        "--gltf",
        type=Path,
        default=None,
        help="also write the first sample as glTF (.glb or .gltf): the 52-joint skeleton, "
        "skinned, with its animation (docs/formats.md)",
    )
    add_smplh_model(generate)
    generate.add_argument(
        "--rig-map",
        type=Path,
        default=None,
        help="YAML rig map (rig joint: SMPL-H joint) for a --body .bvh whose joint names the "
        "shipped maps do not know (docs/formats.md)",
    )
    generate.add_argument(
        "--add-fingers",
        action="store_true",
        help="for a --body .bvh rig without finger joints and a .bvh --out: write the rig back "
        "with SMPL-H finger joints added under its hands, playing the generated fingers",
    )
    generate.add_argument(
        "--hand-mean",
        default=None,
        help="for an SMPL-X --body: 'flat' (hands stored as rotations, AMASS) or the SMPL-X "
        "model .npz whose mean hand pose the file's hands are relative to (BEAT2/EMAGE)",
    )
    generate.add_argument(
        "--body-branch",
        default="diffusion",
        help="body branch: diffusion (the model's body denoiser, default) or an installed "
        "plug-in such as bilateral",
    )
    generate.add_argument(
        "--body-branch-checkpoint",
        type=Path,
        default=None,
        help="model folder of the plug-in body branch (default: the one it ships)",
    )
    generate.add_argument(
        "--text-encoder-checkpoint",
        type=Path,
        default=None,
        help="where the CLIP ViT-L/14 weights are, for models trained with them",
    )
    generate.add_argument(
        "--verbose", action="store_true", help="print timings (load, encode, sample, write)"
    )
    generate.add_argument("--quiet", action="store_true", help="no progress bar")
    generate_batch.add_options(generate)
    generate.set_defaults(handler=run)


def _check_numbers(args: argparse.Namespace) -> None:
    """Refuse numeric options out of range and a text that is not UTF-8, before any work."""
    from both2hands.cli.limits import (
        MAX_FRAMES,
        MAX_SAMPLES,
        check_count,
        check_guidance_option,
        check_seed,
        check_text_option,
        check_timing_temperature_option,
        when_option,
    )

    check_text_option(args.text)
    check_guidance_option(args.guidance)
    check_timing_temperature_option(args.timing_temperature)
    args.when = when_option(args.when)
    check_seed(args.seed)
    check_count(args.steps, "--steps")
    check_count(args.frames, "--frames", high=MAX_FRAMES)
    check_count(args.num_samples, "--num-samples", high=MAX_SAMPLES)


def check_args(args: argparse.Namespace) -> None:
    if args.text is None and args.body is None:
        raise CommandError("give --text, --body or both.")
    if args.text is not None and not args.text.strip():
        raise CommandError("--text is empty; describe the hands, e.g. --text 'make a fist'.")
    _check_outputs(args)
    if args.render is not None:
        from both2hands.render import SUFFIXES  # matplotlib only when a preview is asked for

        if args.render.suffix not in SUFFIXES:
            raise CommandError(
                f"--render {args.render}: unknown suffix; expected one of {', '.join(SUFFIXES)}."
            )
    if args.bvh is not None and args.bvh.suffix != ".bvh":
        raise CommandError(f"--bvh {args.bvh}: use a name ending in .bvh.")
    _check_numbers(args)
    if args.body_branch != "diffusion":
        from both2hands.branches import available_body_branches

        installed = available_body_branches()
        if args.body_branch not in installed:
            raise CommandError(
                f"--body-branch {args.body_branch}: no such body branch is installed "
                f"(available: {', '.join(['diffusion', *installed])})."
            )
        if args.body is None:
            raise CommandError(
                f"--body-branch {args.body_branch} needs a body motion: pass --body."
            )
    if args.body_branch_checkpoint is not None and args.body_branch == "diffusion":
        raise CommandError(
            "--body-branch-checkpoint is for a plug-in body branch; add --body-branch bilateral."
        )


def run(args: argparse.Namespace) -> int | None:
    if generate_batch.is_batch(args):  # --body DIR_OR_GLOB: a whole dataset
        single_file = ("--smplh-model", "--gender", "--add-fingers")
        for flag in single_file:
            if getattr(args, flag.removeprefix("--").replace("-", "_")):
                raise CommandError(f"{flag} is for one body file, not a folder or glob --body.")
        return generate_batch.run(args)
    import time

    from both2hands.pipeline import Both2HandsPipeline

    check_args(args)
    clock = time.perf_counter()
    body = None
    if args.body is not None:
        from both2hands.motion import load_motion

        body = load_motion(
            args.body, up_axis=args.up_axis, rig_map=args.rig_map, hand_mean=args.hand_mean
        )
        if args.verbose and Path(args.body).suffix.lower() == ".bvh":
            _print_rig_report(args)
        if args.verbose:
            how = "detected" if args.up_axis == "auto" else "given"
            print(
                f"body {body.source}: {body.num_frames} frames at {body.fps:g} fps, "
                f"{body.up_axis.upper()}-up ({how})"
            )
    body_model = smplh_mesh(args, None if body is None else body.betas)
    pipe = Both2HandsPipeline.from_pretrained(
        args.checkpoint,
        device=resolve_device(args.device),
        text_encoder_checkpoint=args.text_encoder_checkpoint,
    )
    body_branch = args.body_branch
    if body_branch != "diffusion":
        body_branch = pipe.body_branch(body_branch, args.body_branch_checkpoint)
    load_seconds = time.perf_counter() - clock
    from both2hands.text.errors import TextTooLongError

    try:
        result = pipe(
            text=args.text,
            body=body,
            num_samples=args.num_samples,
            seed=args.seed,
            sampler=args.sampler,
            num_steps=args.steps,
            guidance=args.guidance,
            num_frames=args.frames,
            show_progress=not args.quiet,
            body_branch=body_branch,
            precision=args.precision,
            timing_temperature=args.timing_temperature,
            when=args.when,
        )
    except TextTooLongError as error:
        raise CommandError(
            f"--text is {error.tokens} tokens long (start and end tokens included); the model's "
            f"text encoder takes at most {error.limit}: shorten it."
        ) from None
    clock = time.perf_counter()
    written = result.save(
        args.out, _output_writer(args), also=_extra_writers(args, result, pipe, body_model)
    )
    write_seconds = time.perf_counter() - clock
    for path in written:
        print(f"wrote {path}")
    if args.verbose:
        timings = {"load": load_seconds, **result.timings, "write": write_seconds}
        print(
            "timings: " + ", ".join(f"{name} {seconds:.2f} s" for name, seconds in timings.items())
        )


def _check_outputs(args: argparse.Namespace) -> None:
    """Refuse output names whose format does not fit the body, and outputs that cannot be
    written (a folder, a missing or read-only folder, two outputs on one file), before any work."""
    body_is_bvh = args.body is not None and Path(args.body).suffix.lower() == ".bvh"
    if args.out.suffix not in (".npz", ".bvh"):
        raise CommandError(
            f"--out {args.out}: the output is an AMASS .npz file (or, for a .bvh body, a .bvh); "
            "use a name ending in .npz."
        )
    if args.out.suffix == ".bvh" and not body_is_bvh:
        raise CommandError(
            f"--out {args.out}: a .bvh output is the --body BVH file with generated fingers; "
            "give --body take.bvh, or write .npz and add --bvh for the SMPL-H skeleton."
        )
    check_output_paths(_output_paths(args))
    if args.add_fingers and args.out.suffix != ".bvh":
        raise CommandError(
            "--add-fingers writes the --body BVH rig back with finger joints added; give "
            "--body take.bvh and --out take_with_fingers.bvh."
        )
    if args.out.suffix == ".bvh":
        _check_rig_fingers(args)
    if args.gltf is not None and args.gltf.suffix not in (".glb", ".gltf"):
        raise CommandError(f"--gltf {args.gltf}: use a name ending in .glb or .gltf.")
    check_smplh_model(args)
    if args.rig_map is not None and not body_is_bvh:
        raise CommandError("--rig-map maps the joints of a --body .bvh; the body is not one.")
    if args.body is not None and Path(args.body).suffix.lower() == ".npz":
        from both2hands.motion.smplx_npz import check_hand_mean

        if Path(args.body).is_file():
            check_hand_mean(args.body, args.hand_mean)


def _check_rig_fingers(args: argparse.Namespace) -> None:
    """Refuse a .bvh output of a rig without finger joints unless ``--add-fingers`` adds them,
    and ``--add-fingers`` for a rig that has them."""
    from both2hands.motion.retarget import retarget_bvh

    has_fingers = bool(retarget_bvh(args.body, args.rig_map).finger_joints())
    if not has_fingers and not args.add_fingers:
        raise CommandError(
            f"--out {args.out}: the rig of {args.body} has no finger joints to write hands "
            "onto; add --add-fingers to write it back with SMPL-H finger joints added, write an "
            ".npz instead, or map its fingers in a rig map (--rig-map)."
        )
    if has_fingers and args.add_fingers:
        raise CommandError(
            f"--add-fingers: the rig of {args.body} already has finger joints; the hands are "
            "written onto them without it."
        )


def _output_paths(args: argparse.Namespace) -> list[tuple[str, Path]]:
    """Return ``(flag, path)`` for every file the request writes: each sample's, then the extras."""
    from both2hands.batch import sample_paths
    from both2hands.cli.limits import MAX_SAMPLES

    count = args.num_samples if 1 <= args.num_samples <= MAX_SAMPLES else 1  # else refused later
    outputs = [("--out", path) for path in sample_paths(args.out, count)]
    extras = [("--bvh", args.bvh), ("--gltf", args.gltf), ("--render", args.render)]
    return outputs + [(flag, path) for flag, path in extras if path is not None]


def _print_rig_report(args: argparse.Namespace) -> None:
    from both2hands.motion.retarget import retarget_bvh

    for line in retarget_bvh(args.body, args.rig_map).report():
        print(line)


def _extra_writers(
    args: argparse.Namespace, result, pipe, body_model
) -> dict[Path, Callable[[Path], object]]:
    """Return the writers of ``--bvh``, ``--gltf`` and ``--render`` (the first sample), by path;
    they are written with the samples, all or nothing (``GenerationResult.save``). With
    ``--smplh-model`` (``body_model``) the glTF holds its mesh and the glTF and BVH its skeleton."""
    first = result.motions[0]
    skeleton = pipe.model.skeleton if body_model is None else body_model.skeleton
    writers: dict[Path, Callable[[Path], object]] = {}
    if args.bvh is not None:
        from both2hands.motion import save_bvh

        writers[args.bvh] = lambda path: save_bvh(path, first, skeleton)
    if args.gltf is not None:
        from both2hands.motion.gltf import save_gltf

        writers[args.gltf] = lambda path: save_gltf(
            path, first, None if body_model else skeleton, body_model=body_model
        )
    if args.render is not None:
        from both2hands.render import render_motion

        title = args.text or "body-conditioned hands"
        writers[args.render] = lambda path: render_motion(
            first, path, skeleton=pipe.model.skeleton, title=title
        )
    return writers


def _output_writer(args: argparse.Namespace):
    """Return the writer of one ``--out`` file: the body file's own format (BVH, SMPL-X) or AMASS."""
    from functools import partial

    if args.add_fingers:
        from both2hands.motion.retarget import write_bvh_hands

        return lambda path, motion: write_bvh_hands(
            args.body, motion, path, args.rig_map, add_fingers=True
        )
    from both2hands.motion.io import save_like_source

    return partial(
        save_like_source, source=args.body, rig_map=args.rig_map, hand_mean=args.hand_mean
    )
