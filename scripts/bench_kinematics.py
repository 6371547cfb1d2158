"""Print FK throughput (frames/s) against smplx.lbs.batch_rigid_transform on the same input.

Usage: python scripts/bench_kinematics.py [--batch 64] [--frames 150] [--repeats 20]
"""

from __future__ import annotations

import argparse
import time

import torch
from smplx.lbs import batch_rigid_transform

from both2hands.geometry import PARENTS, Skeleton, axis_angle_to_matrix, forward_kinematics


def _best_seconds(function, repeats: int) -> float:
    function()  # warm-up
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        function()
        best = min(best, time.perf_counter() - start)
    return best


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args(argv)

    torch.manual_seed(0)
    frames = args.batch * args.frames
    skeleton = Skeleton.default()
    rotations = axis_angle_to_matrix(torch.randn(frames, 52, 3))
    offsets = skeleton.offsets.float()
    rest_joints = skeleton.rest_joints().float().expand(frames, 52, 3).contiguous()
    parents = torch.tensor(PARENTS)

    with torch.inference_mode():
        _, ours = forward_kinematics(rotations, offsets, PARENTS)
        theirs, _ = batch_rigid_transform(rotations, rest_joints, parents, dtype=torch.float32)
        max_difference = (ours - theirs).abs().max().item()
        ours_s = _best_seconds(
            lambda: forward_kinematics(rotations, offsets, PARENTS), args.repeats
        )
        theirs_s = _best_seconds(
            lambda: batch_rigid_transform(rotations, rest_joints, parents, dtype=torch.float32),
            args.repeats,
        )

    print(
        f"input: {args.batch} x {args.frames} frames x 52 joints, float32, {torch.get_num_threads()} threads"
    )
    print(f"both2hands.forward_kinematics: {frames / ours_s:,.0f} frames/s ({ours_s * 1e3:.2f} ms)")
    print(
        f"smplx batch_rigid_transform:   {frames / theirs_s:,.0f} frames/s ({theirs_s * 1e3:.2f} ms)"
    )
    print(f"max |difference| of joint positions: {max_difference:.2e} m")
    print(f"speedup_vs_smplx={theirs_s / ours_s:.2f}")


if __name__ == "__main__":
    main()
