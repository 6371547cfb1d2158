"""``both2hands render``: a skeleton preview of a motion file, or a glTF of it."""

from __future__ import annotations

import argparse
from pathlib import Path

from both2hands.cli.common import CommandError, add_smplh_model, check_smplh_model, smplh_mesh
from both2hands.cli.outputs import check_output_paths


def register(commands: argparse._SubParsersAction) -> None:
    """Add the ``render`` command to ``commands``."""
    render = commands.add_parser(
        "render",
        help="draw a skeleton preview (GIF, MP4 or PNG strip) of a motion file, or write it as glTF",
    )
    render.add_argument(
        "motion",
        help="AMASS or SMPL-X .npz, a .bvh, BOTH57M .p or synthetic dataset clip as PATH#INDEX, "
        "or 'demo' for the built-in motion",
    )
    render.add_argument("--out", type=Path, default=None, help="preview file: .gif, .mp4 or .png")
    render.add_argument(
        "--gltf",
        type=Path,
        default=None,
        help="write the motion as glTF (.glb or .gltf): the skinned 52-joint skeleton and its "
        "animation, for Blender, Unity or three.js (docs/formats.md)",
    )
    add_smplh_model(render)
    render.add_argument(
        "--fps", type=float, default=None, help="playback frame rate (default: the motion's)"
    )
    render.add_argument(
        "--max-frames", type=int, default=None, help="draw at most this many frames"
    )
    render.set_defaults(handler=run)


def run(args: argparse.Namespace) -> None:
    if args.out is None and args.gltf is None:
        raise CommandError("give --out PREVIEW (.gif, .mp4, .png), --gltf FILE.glb, or both.")
    if args.gltf is not None and args.gltf.suffix not in (".glb", ".gltf"):
        raise CommandError(f"--gltf {args.gltf}: use a name ending in .glb or .gltf.")
    check_smplh_model(args)
    outputs = [(flag, path) for flag, path in (("--out", args.out), ("--gltf", args.gltf)) if path]
    check_output_paths(outputs)
    from both2hands.files import staged_writes
    from both2hands.motion import load_motion
    from both2hands.motion.demo import demo_motion

    motion = demo_motion() if args.motion == "demo" else load_motion(args.motion)
    body_model = smplh_mesh(args, motion.betas)
    with staged_writes([path for _, path in outputs]) as temporaries:
        for (flag, _), temporary in zip(outputs, temporaries, strict=True):
            if flag == "--out":
                from both2hands.render import render_motion

                render_motion(motion, temporary, fps=args.fps, max_frames=args.max_frames)
            else:
                from both2hands.motion.gltf import save_gltf

                mesh = {} if body_model is None else {"body_model": body_model}
                save_gltf(temporary, motion, **mesh)
    for _, path in outputs:
        print(f"wrote {path}")
