"""Render the results page's before/after strip: two models' hands on one body, the same seed.

Usage: python scripts/make_before_after.py --before DIR [--after DIR]
    [--body ../shared/fixtures/amass/amass_sample.npz] [--text TEXT]
    [--out docs/images/amass_before_after.png] [--frames 6] [--num-steps N]

``--after`` defaults to the shipped model; ``--before`` is the model it replaced (a folder).
Without ``--text`` both generate from the body alone, as the page's strip of the AMASS sample
(a real capture with no text). Each row is ``render_strip`` of one model's output, seed 0.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from both2hands import Both2HandsPipeline
from both2hands.render import render_strip

AMASS_SAMPLE = Path(__file__).resolve().parents[1].parent / "shared/fixtures/amass/amass_sample.npz"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True, help="the replaced model's folder")
    parser.add_argument("--after", type=Path, default=None, help="default: the shipped model")
    parser.add_argument("--body", default=str(AMASS_SAMPLE))
    parser.add_argument("--text", default=None, help="default: none, the body alone")
    parser.add_argument("--out", type=Path, default=Path("docs/images/amass_before_after.png"))
    parser.add_argument("--frames", type=int, default=6, help="frames per row")
    parser.add_argument(
        "--num-steps", type=int, default=None, help="sampling steps (default: the sampler's)"
    )
    args = parser.parse_args(argv)
    rows = (("previous default model", args.before), ("shipped default model", args.after))
    motions = [
        Both2HandsPipeline.from_pretrained(folder)(
            text=args.text, body=args.body, seed=0, num_steps=args.num_steps
        ).motions[0]
        for _, folder in rows
    ]
    titles = [title for title, _ in rows]
    print(f"wrote {render_strip(motions, args.out, titles=titles, num_frames=args.frames)}")


if __name__ == "__main__":
    main()
