"""The ``both2hands`` command line. The only module that parses arguments; each command is thin."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path
from typing import NoReturn

from both2hands import __version__
from both2hands.config import PRECISIONS

EXIT_USAGE = 2


class CommandError(Exception):
    """A user-facing failure: printed as one line, exit status 2."""


def _cmd_render(args: argparse.Namespace) -> None:
    from both2hands.motion import load_motion
    from both2hands.motion.demo import demo_motion
    from both2hands.render import render_motion

    motion = demo_motion() if args.motion == "demo" else load_motion(args.motion)
    written = render_motion(motion, args.out, fps=args.fps, max_frames=args.max_frames)
    print(f"wrote {written}")


def _cmd_data_synth(args: argparse.Namespace) -> None:
    from both2hands.motion.synthetic import write_dataset

    manifest = write_dataset(
        args.out, num_clips=args.clips, seed=args.seed, show_progress=not args.quiet
    )
    print(f"wrote {manifest}")


def _resolve_device(name: str) -> str:
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise CommandError("--device cuda: no CUDA device is available; use --device cpu or auto.")
    return name


def _check_generate_args(args: argparse.Namespace) -> None:
    if args.text is None and args.body is None:
        raise CommandError("give --text, --body or both.")
    if args.text is not None and not args.text.strip():
        raise CommandError("--text is empty; describe the hands, e.g. --text 'make a fist'.")
    if args.out.suffix != ".npz":
        raise CommandError(
            f"--out {args.out}: the output is an AMASS .npz file; use a name ending in .npz."
        )
    if args.render is not None:
        from both2hands.render import SUFFIXES  # matplotlib only when a preview is asked for

        if args.render.suffix not in SUFFIXES:
            raise CommandError(
                f"--render {args.render}: unknown suffix; expected one of {', '.join(SUFFIXES)}."
            )
    if args.bvh is not None and args.bvh.suffix != ".bvh":
        raise CommandError(f"--bvh {args.bvh}: use a name ending in .bvh.")
    if args.num_samples < 1:
        raise CommandError(f"--num-samples must be at least 1, got {args.num_samples}.")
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


def _cmd_generate(args: argparse.Namespace) -> None:
    import time

    from both2hands.motion import save_bvh
    from both2hands.pipeline import Both2HandsPipeline

    _check_generate_args(args)
    clock = time.perf_counter()
    body = None
    if args.body is not None:
        from both2hands.motion import load_motion

        body = load_motion(args.body, up_axis=args.up_axis)
        if args.verbose:
            how = "detected" if args.up_axis == "auto" else "given"
            print(
                f"body {body.source}: {body.num_frames} frames at {body.fps:g} fps, "
                f"{body.up_axis.upper()}-up ({how})"
            )
    pipe = Both2HandsPipeline.from_pretrained(
        args.checkpoint,
        device=_resolve_device(args.device),
        text_encoder_checkpoint=args.text_encoder_checkpoint,
    )
    body_branch = args.body_branch
    if body_branch != "diffusion":
        body_branch = pipe.body_branch(body_branch, args.body_branch_checkpoint)
    load_seconds = time.perf_counter() - clock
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
    )
    clock = time.perf_counter()
    written = result.save(args.out)
    if args.bvh is not None:
        save_bvh(args.bvh, result.motions[0], pipe.model.skeleton)
        written.append(args.bvh)
    if args.render is not None:
        from both2hands.render import render_motion

        title = args.text or "body-conditioned hands"
        written.append(
            render_motion(result.motions[0], args.render, skeleton=pipe.model.skeleton, title=title)
        )
    write_seconds = time.perf_counter() - clock
    for path in written:
        print(f"wrote {path}")
    if args.verbose:
        timings = {"load": load_seconds, **result.timings, "write": write_seconds}
        print(
            "timings: " + ", ".join(f"{name} {seconds:.2f} s" for name, seconds in timings.items())
        )


def _write_json(path: Path, content: dict) -> None:
    import json

    from both2hands.motion.io import atomic_write

    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_write(path) as file:
        file.write((json.dumps(content, indent=2) + "\n").encode())


def _cmd_gate(args: argparse.Namespace) -> None:
    from both2hands import Both2HandsPipeline
    from both2hands.evaluation.gate import GATE_SPLITS, format_gate, run_gate

    pipe = Both2HandsPipeline.from_pretrained(args.checkpoint)
    report = run_gate(
        pipe,
        args.data,
        splits=GATE_SPLITS if args.split is None else (args.split,),
        max_clips=150 if args.max_clips is None else args.max_clips,
        novel_body=args.gate_body,
        sampler=args.sampler or "dpm",
        num_steps=args.num_steps,
        guidance=args.guidance,
        precision=args.precision,
    )
    print(format_gate(report))
    if args.out is not None:
        _write_json(args.out, {**report.to_dict(), "provenance": _provenance(args)})


def _provenance(args: argparse.Namespace, files: list[str] | None = None) -> dict:
    """SHA-256 digests of the model, the dataset and the real files a result was computed on."""
    from both2hands.evaluation.provenance import provenance
    from both2hands.pipeline import DEFAULT_MODEL_PATH

    real = {f"file_{k}": path.split("#")[0] for k, path in enumerate(files or [])}
    return provenance(model=args.checkpoint or DEFAULT_MODEL_PATH, data=args.data, **real)


def _cmd_real(args: argparse.Namespace) -> None:
    from both2hands import Both2HandsPipeline
    from both2hands.evaluation.real import format_real_report, real_motion_report

    if args.gate or args.data is not None:
        raise CommandError("--real scores real files on their own; drop --gate and --data.")
    pipe = Both2HandsPipeline.from_pretrained(args.checkpoint)
    report = real_motion_report(
        pipe,
        args.real,
        sampler=args.sampler or "dpm",
        num_steps=args.num_steps,
        guidance=args.guidance,
        precision=args.precision,
    )
    print(format_real_report(report))
    if args.out is not None:
        _write_json(args.out, {**report.to_dict(), "provenance": _provenance(args, args.real)})


def _cmd_evaluate(args: argparse.Namespace) -> None:
    if args.real:
        return _cmd_real(args)
    if args.data is None:
        raise CommandError(
            "--data: give the synthetic dataset folder (or --real FILE ... for real files)."
        )
    if args.gate:
        return _cmd_gate(args)
    from both2hands.evaluation.protocol import ProtocolConfig, run_protocol

    if args.checkpoint is None:
        from both2hands.pipeline import DEFAULT_MODEL_PATH

        args.checkpoint = DEFAULT_MODEL_PATH

    config = ProtocolConfig(
        split=args.split or "test",
        max_clips=args.max_clips,
        num_steps=args.num_steps,
        guidance=args.guidance,
        precision=args.precision,
        **({} if args.mm_replications is None else {"mm_replications": args.mm_replications}),
    )
    run_protocol(
        args.checkpoint,
        args.data,
        evaluator_dir=args.evaluator,
        sampler=args.sampler,
        replications=args.replications,
        quick=args.quick,
        out=args.out,
        config=config,
    )


def _cmd_evaluator_train(args: argparse.Namespace) -> None:
    from both2hands.evaluation.training import train_evaluator

    train_evaluator(args.data, args.out, show_progress=not args.quiet)
    print(f"evaluator folder: {args.out}")


def _cmd_train(args: argparse.Namespace) -> None:
    from both2hands.training import load_train_config, train

    config = load_train_config(args.config)
    if args.output_dir is not None:
        config = replace(config, output_dir=str(args.output_dir))
    if args.stop_after is not None and args.stop_after < 1:
        raise CommandError(f"--stop-after must be a positive step count, got {args.stop_after}.")
    model = train(
        config,
        resume=not args.no_resume,
        show_progress=not args.quiet,
        stop_after=args.stop_after,
        init_from=args.init_from,
    )
    print(f"model folder: {model}")


def _add_precision(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--precision",
        choices=PRECISIONS,
        default="float32",
        help="the denoisers' arithmetic: bfloat16 autocast is faster on CPUs with bfloat16 "
        "instructions and on GPUs, with slightly different results (default float32)",
    )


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


def build_parser() -> argparse.ArgumentParser:
    """Return the argument parser of the ``both2hands`` command."""
    parser = OneLineArgumentParser(
        prog="both2hands", description="Generate 3D two-hand motion from text and/or body motion."
    )
    parser.add_argument("--version", action="version", version=f"both2hands {__version__}")
    commands = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    generate = commands.add_parser(
        "generate",
        help="generate two-hand motion for a text and/or a body motion",
        description="Writes the body file's AMASS layout with generated hands in poses[:, 66:156]; "
        "every other key of the input is kept. Without --body, the hands are generated on a still "
        "neutral body of --frames frames.",
    )
    generate.add_argument("--text", default=None, help='what the hands do, e.g. "make a fist"')
    generate.add_argument(
        "--body", default=None, help="AMASS SMPL+H .npz, or FILE.p#INDEX / DATASET_FOLDER#INDEX"
    )
    generate.add_argument(
        "--up-axis",
        choices=("auto", "y", "z"),
        default="auto",
        help="the body file's up axis (default auto: read from the body; AMASS files are "
        "usually Z-up); the output keeps the file's own frame",
    )
    generate.add_argument(
        "--out", required=True, type=Path, help="output .npz (K samples: NAME_000.npz, ...)"
    )
    generate.add_argument(
        "--checkpoint", type=Path, default=None, help="model folder (default: the shipped model)"
    )
    generate.add_argument(
        "--sampler",
        choices=("ddpm", "ddim", "dpm"),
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
        help="text guidance scale (1: none, the paper; default: the model's, 2.5 for the shipped one)",
    )
    generate.add_argument(
        "--num-samples", type=int, default=1, help="samples to generate (default 1)"
    )
    generate.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    generate.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")
    _add_precision(generate)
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
    generate.set_defaults(handler=_cmd_generate)

    render = commands.add_parser(
        "render", help="draw a skeleton preview (GIF, MP4 or PNG strip) of a motion file"
    )
    render.add_argument(
        "motion",
        help="AMASS .npz, BOTH57M .p or synthetic dataset clip as PATH#INDEX, or 'demo' for the built-in motion",
    )
    render.add_argument("--out", required=True, type=Path, help="output file: .gif, .mp4 or .png")
    render.add_argument(
        "--fps", type=float, default=None, help="playback frame rate (default: the motion's)"
    )
    render.add_argument(
        "--max-frames", type=int, default=None, help="draw at most this many frames"
    )
    render.set_defaults(handler=_cmd_render)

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
        "its stage-1 steps); the recipe's stage-1 settings must equal RUN's, only the blender, "
        "its loss, the stage-2 settings, sampling defaults, output and logging may differ. "
        "A run folder that holds a saved state resumes instead",
    )
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    train.set_defaults(handler=_cmd_train)

    evaluate = commands.add_parser(
        "evaluate",
        help="run the evaluation protocol (R-precision, FID, ..., gesture accuracy), the gesture "
        "gate (--gate) or the real-motion report (--real)",
    )
    evaluate.add_argument(
        "--checkpoint", type=Path, default=None, help="model folder (default: the shipped model)"
    )
    evaluate.add_argument(
        "--data", type=Path, default=None, help="synthetic dataset folder (not with --real)"
    )
    evaluate.add_argument(
        "--evaluator", type=Path, default=None, help="evaluator folder (default: the shipped one)"
    )
    evaluate.add_argument(
        "--split", default=None, help="split to evaluate (default test; the gate: both test splits)"
    )
    evaluate.add_argument(
        "--max-clips",
        type=int,
        default=None,
        help="evaluate only the first N clips (the gate: 150 of each split)",
    )
    evaluate.add_argument(
        "--gate",
        action="store_true",
        help="run the gesture gate instead of the protocol: is each requested hand shape made? "
        "(synthetic benchmark only; see docs/evaluation.md)",
    )
    evaluate.add_argument(
        "--gate-body",
        type=Path,
        default=None,
        help="body the gate's novel prompts are generated on (default examples/body.npz)",
    )
    evaluate.add_argument(
        "--real",
        nargs="+",
        default=None,
        metavar="FILE",
        help="instead of the protocol, the real-motion report on files with real hands: BOTH57M "
        ".p (every clip, or FILE.p#INDEX; each generated with its first hand text) or AMASS .npz "
        "(generated from the body alone): jerk, joint-angle range, MPJRE and L2 against the real "
        "hands, beside the flat-hand and mean-pose baselines (seed 0)",
    )
    evaluate.add_argument("--sampler", choices=("ddpm", "ddim", "dpm"), default=None)
    evaluate.add_argument(
        "--num-steps",
        type=int,
        default=None,
        help="sampler steps (default: dpm 20, ddim 50, ddpm 1000)",
    )
    evaluate.add_argument(
        "--guidance",
        type=float,
        default=None,
        help="text guidance scale (default: the model's; results.json records the one used)",
    )
    evaluate.add_argument("--replications", type=int, default=None, help="default 20")
    _add_precision(evaluate)
    evaluate.add_argument(
        "--mm-replications",
        type=int,
        default=None,
        help="replications that also measure MultiModality, 100 conditions x 30 samples each "
        "(default 5; 0 skips it)",
    )
    evaluate.add_argument(
        "--quick",
        action="store_true",
        help="a smoke test: 64 clips, 3 replications (about 2 minutes on 2 CPU cores)",
    )
    evaluate.add_argument(
        "--out", type=Path, default=None, help="write results.json (or the gate's or --real's JSON)"
    )
    evaluate.set_defaults(handler=_cmd_evaluate)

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
    evaluator_train.set_defaults(handler=_cmd_evaluator_train)

    data = commands.add_parser("data", help="dataset tools")
    data_commands = data.add_subparsers(dest="data_command", metavar="DATA_COMMAND", required=True)
    synth = data_commands.add_parser(
        "synth", help="write the synthetic paired text/body/hands benchmark"
    )
    synth.add_argument("--out", required=True, type=Path, help="dataset folder to create")
    synth.add_argument("--clips", type=int, default=2000, help="number of clips (default 2000)")
    synth.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    synth.add_argument("--quiet", action="store_true", help="no progress bar")
    synth.set_defaults(handler=_cmd_data_synth)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; return the exit status (0 success, 2 bad input)."""
    import subprocess

    args = parse_arguments(build_parser(), argv)
    if isinstance(args, int):
        return args
    try:
        args.handler(args)
    except (
        CommandError,
        FileNotFoundError,
        ValueError,
        OSError,
        subprocess.CalledProcessError,
    ) as error:
        print(f"both2hands {args.command}: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    return 0


if __name__ == "__main__":
    sys.exit(main())
