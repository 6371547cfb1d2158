"""``both2hands evaluate``: the evaluation protocol, the gesture gate (``--gate``) or the
real-motion report (``--real``)."""

from __future__ import annotations

import argparse
from pathlib import Path

from both2hands.cli.common import (
    SAMPLERS,
    CommandError,
    add_checkpoint,
    add_precision,
    add_timing_temperature,
    write_json,
)


def register(commands: argparse._SubParsersAction) -> None:
    """Add the ``evaluate`` command to ``commands``."""
    evaluate = commands.add_parser(
        "evaluate",
        help="run the evaluation protocol (R-precision, FID, ..., gesture accuracy), the gesture "
        "gate (--gate) or the real-motion report (--real)",
    )
    add_checkpoint(evaluate)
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
        "--seed", type=int, default=0, help="the gate's sampling noise (default 0, the gate's)"
    )
    evaluate.add_argument(
        "--body-branch",
        default="diffusion",
        help="the gate's body branch: diffusion (default), an installed plug-in such as "
        "bilateral, or none (the text branch alone projected onto each body: a diagnosis)",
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
    evaluate.add_argument(
        "--real-seeds",
        type=int,
        default=1,
        metavar="N",
        help="with --real: draw the report with sampling seeds 0 to N-1 and add each seed's "
        "pooled figures and their mean with its 95 %% interval; the table and the JSON's clips "
        "stay seed 0's (default 1)",
    )
    evaluate.add_argument("--sampler", choices=SAMPLERS, default=None)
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
    add_precision(evaluate)
    add_timing_temperature(evaluate)
    evaluate.add_argument(
        "--mm-replications",
        type=int,
        default=None,
        help="replications that also measure MultiModality (default 5; 0 skips it)",
    )
    evaluate.add_argument(
        "--mm-conditions",
        type=int,
        default=None,
        help="MultiModality's conditions per replication (default 100, the paper's)",
    )
    evaluate.add_argument(
        "--mm-samples",
        type=int,
        default=None,
        help="MultiModality's samples per condition (default 30, the paper's; at least 2)",
    )
    evaluate.add_argument(
        "--no-wrong-text",
        action="store_true",
        help="skip the wrong_text reference row (it samples every replication's text branch a "
        "second time)",
    )
    evaluate.add_argument(
        "--quick",
        action="store_true",
        help="a smoke test: 64 clips, 3 replications (about 2 minutes on 2 CPU cores)",
    )
    evaluate.add_argument(
        "--out", type=Path, default=None, help="write results.json (or the gate's or --real's JSON)"
    )
    evaluate.add_argument(
        "--resume",
        action="store_true",
        help="the protocol: read the replications an interrupted or shorter run with the same "
        "settings kept beside --out (OUT.partial/) and compute only the rest",
    )
    evaluate.set_defaults(handler=run)


def _gate(args: argparse.Namespace) -> None:
    from both2hands import Both2HandsPipeline
    from both2hands.evaluation.gate import GATE_SPLITS, format_gate, run_gate

    pipe = Both2HandsPipeline.from_pretrained(args.checkpoint)
    report = run_gate(
        pipe,
        args.data,
        splits=GATE_SPLITS if args.split is None else (args.split,),
        max_clips=150 if args.max_clips is None else args.max_clips,
        novel_body=args.gate_body,
        seed=args.seed,
        body_branch=None if args.body_branch == "none" else args.body_branch,
        sampler=args.sampler or "dpm",
        num_steps=args.num_steps,
        guidance=args.guidance,
        precision=args.precision,
        timing_temperature=args.timing_temperature,
    )
    print(format_gate(report))
    if args.out is not None:
        write_json(args.out, {**report.to_dict(), "provenance": _provenance(args)})


def _provenance(args: argparse.Namespace, files: list[str] | None = None) -> dict:
    """SHA-256 digests of the model, the dataset and the real files a result was computed on."""
    from both2hands.evaluation.provenance import provenance
    from both2hands.pipeline import DEFAULT_MODEL_PATH

    real = {f"file_{k}": path.split("#")[0] for k, path in enumerate(files or [])}
    return provenance(model=args.checkpoint or DEFAULT_MODEL_PATH, data=args.data, **real)


def _real(args: argparse.Namespace) -> None:
    from both2hands import Both2HandsPipeline
    from both2hands.evaluation.real import (
        format_real_report,
        format_real_seeds,
        real_motion_seeds,
    )

    if args.gate or args.data is not None:
        raise CommandError("--real scores real files on their own; drop --gate and --data.")
    pipe = Both2HandsPipeline.from_pretrained(args.checkpoint)
    reports, summary = real_motion_seeds(
        pipe,
        args.real,
        range(args.real_seeds),
        progress=args.real_seeds > 1,
        sampler=args.sampler or "dpm",
        num_steps=args.num_steps,
        guidance=args.guidance,
        precision=args.precision,
        timing_temperature=args.timing_temperature,
    )
    print(format_real_report(reports[0]))
    figures = reports[0].to_dict()
    if args.real_seeds > 1:
        print(format_real_seeds(summary))
        figures["seeds"] = summary.to_dict()
    if args.out is not None:
        write_json(args.out, {**figures, "provenance": _provenance(args, args.real)})


def _check_numbers(args: argparse.Namespace) -> None:
    """Refuse numeric options out of range before any work."""
    from both2hands.cli.limits import (
        check_count,
        check_guidance_option,
        check_seed,
        check_timing_temperature_option,
    )

    check_guidance_option(args.guidance)
    check_timing_temperature_option(args.timing_temperature)
    check_seed(args.seed)
    check_count(args.max_clips, "--max-clips")
    check_count(args.real_seeds, "--real-seeds")
    check_count(args.num_steps, "--num-steps")
    check_count(args.replications, "--replications")
    check_count(args.mm_replications, "--mm-replications", low=0)
    check_count(args.mm_conditions, "--mm-conditions")
    check_count(args.mm_samples, "--mm-samples", low=2)


def run(args: argparse.Namespace) -> None:
    _check_numbers(args)
    if args.resume and (args.real or args.gate):
        raise CommandError("--resume is the protocol's; the gate and --real run in one go.")
    if args.real:
        return _real(args)
    if args.real_seeds != 1:
        raise CommandError("--real-seeds is --real's; add --real FILE ....")
    if args.data is None:
        raise CommandError(
            "--data: give the synthetic dataset folder (or --real FILE ... for real files)."
        )
    if args.gate:
        return _gate(args)
    if args.seed != 0 or args.body_branch != "diffusion":
        raise CommandError("--seed and --body-branch are the gate's; add --gate.")
    if args.resume and args.out is None:
        raise CommandError("--resume: give --out; the finished replications are kept beside it.")
    from both2hands.evaluation.protocol import ProtocolConfig, run_protocol

    if args.checkpoint is None:
        from both2hands.pipeline import DEFAULT_MODEL_PATH

        args.checkpoint = DEFAULT_MODEL_PATH

    least = ProtocolConfig.r_precision_batch
    if args.max_clips is not None and args.max_clips < least:
        raise CommandError(
            f"--max-clips {args.max_clips}: the protocol ranks each text against {least} motions "
            f"(R-precision), so it needs at least {least} clips (the gate, --gate, does not)."
        )
    config = ProtocolConfig(
        split=args.split or "test",
        max_clips=args.max_clips,
        num_steps=args.num_steps,
        guidance=args.guidance,
        precision=args.precision,
        timing_temperature=args.timing_temperature,
        wrong_text=not args.no_wrong_text,
        **{
            key: value
            for key, value in (
                ("mm_replications", args.mm_replications),
                ("mm_conditions", args.mm_conditions),
                ("mm_samples", args.mm_samples),
            )
            if value is not None
        },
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
        resume=args.resume,
    )
