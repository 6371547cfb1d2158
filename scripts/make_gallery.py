"""Render the README gallery: the shipped model on the example body for a few prompts.

Usage: python scripts/make_gallery.py [--checkpoint DIR] [--body examples/body.npz]
    [--out docs/images/gallery.png] [--num-steps N]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from both2hands import Both2HandsPipeline
from both2hands.render import render_strip

PROMPTS = (
    "make a fist",
    "show a thumbs up with your left hand",
    "point with the right index finger while the left hand rests",
    "both hands make a peace sign",
)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=None)
    parser.add_argument("--body", default="examples/body.npz")
    parser.add_argument("--out", type=Path, default=Path("docs/images/gallery.png"))
    parser.add_argument(
        "--num-steps", type=int, default=None, help="sampling steps (default: the sampler's)"
    )
    args = parser.parse_args(argv)
    pipe = Both2HandsPipeline.from_pretrained(args.checkpoint)
    motions = [
        pipe(text=prompt, body=args.body, seed=0, num_steps=args.num_steps).motions[0]
        for prompt in PROMPTS
    ]
    print(
        f"wrote {render_strip(motions, args.out, titles=[f'“{p}”' for p in PROMPTS], num_frames=5)}"
    )


if __name__ == "__main__":
    main()
