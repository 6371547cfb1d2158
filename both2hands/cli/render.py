"""``both2hands render``: a skeleton preview of a motion file."""

from __future__ import annotations

import argparse
from pathlib import Path


def register(commands: argparse._SubParsersAction) -> None:
    """Add the ``render`` command to ``commands``."""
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
    render.set_defaults(handler=run)


def run(args: argparse.Namespace) -> None:
    from both2hands.motion import load_motion
    from both2hands.motion.demo import demo_motion
    from both2hands.render import render_motion

    motion = demo_motion() if args.motion == "demo" else load_motion(args.motion)
    written = render_motion(motion, args.out, fps=args.fps, max_frames=args.max_frames)
    print(f"wrote {written}")
