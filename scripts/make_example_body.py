"""Write examples/body.npz: a body motion of about 10 s from the project's synthetic generator.

Takes the longest clip of the synthetic test split whose arms move (a raise, point, wave,
reach or beat program; the first one on ties) and saves it in the AMASS SMPL+H layout, Z-up as
AMASS files are (the synthetic data is Y-up), with relaxed hands.

Usage: python scripts/make_example_body.py [--data data/synthetic] [--out examples/body.npz]
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

import numpy as np

from both2hands.motion import save_amass
from both2hands.motion.synthetic import load_synthetic_split

MOVING_ARMS = ("raise_arm", "raise_both", "point", "wave_arm", "reach", "beat")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=Path("data/synthetic"))
    parser.add_argument("--out", type=Path, default=Path("examples/body.npz"))
    args = parser.parse_args(argv)
    records = json.loads((args.data / "test.json").read_text())
    clips = load_synthetic_split(args.data, "test")
    moving = [
        (clip.num_frames, -index, clip)
        for index, (record, clip) in enumerate(zip(records, clips, strict=True))
        if record["spec"]["body"]["kind"] in MOVING_ARMS
    ]
    if not moving:
        raise SystemExit(f"{args.data}: no test clip with moving arms")
    clip = max(moving, key=lambda item: item[:2])[2]
    example = replace(
        clip, hand_pose=np.zeros_like(clip.hand_pose), texts={"body": clip.texts["body"]}, extras={}
    ).in_up_axis("z")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    save_amass(args.out, example)
    print(
        f"wrote {args.out}: {example.num_frames} frames at {example.fps} fps; body: {clip.texts['body'][0]}"
    )


if __name__ == "__main__":
    main()
