"""Print FK throughput (frames/s) against smplx.lbs.batch_rigid_transform on the same input.

The two are timed in turn, call after call in the same process, and each figure is the median
over the repeats, so that load from other work on the machine hits both alike.

Usage: python scripts/bench_kinematics.py [--batch 64] [--frames 150] [--repeats 20] [--out record.json]

``--out FILE`` also writes the run as JSON: the command, every printed line, the last line's
figures and the machine (``both2hands.benchmarking``).
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import torch
from smplx.lbs import batch_rigid_transform

from both2hands.benchmarking import recorded_run
from both2hands.geometry import PARENTS, Skeleton, axis_angle_to_matrix, forward_kinematics


def _median_seconds(functions: list[Callable[[], object]], repeats: int) -> list[float]:
    """Return each function's median seconds per call, the functions called in turn."""
    for function in functions:
        function()  # warm-up
    seconds: list[list[float]] = [[] for _ in functions]
    for _ in range(repeats):
        for function, times in zip(functions, seconds, strict=True):
            start = time.perf_counter()
            function()
            times.append(time.perf_counter() - start)
    return [statistics.median(times) for times in seconds]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--frames", type=int, default=150)
    parser.add_argument("--repeats", type=int, default=20)
    parser.add_argument(
        "--out", type=Path, default=None, help="also write this run's record as JSON"
    )
    args = parser.parse_args(argv)
    with recorded_run(args.out, "bench_kinematics", argv):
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
            ours_s, theirs_s = _median_seconds(
                [
                    lambda: forward_kinematics(rotations, offsets, PARENTS),
                    lambda: batch_rigid_transform(
                        rotations, rest_joints, parents, dtype=torch.float32
                    ),
                ],
                args.repeats,
            )

        print(
            f"input: {args.batch} x {args.frames} frames x 52 joints, float32, {torch.get_num_threads()} threads"
        )
        print(
            f"both2hands.forward_kinematics: {frames / ours_s:,.0f} frames/s ({ours_s * 1e3:.2f} ms)"
        )
        print(
            f"smplx batch_rigid_transform:   {frames / theirs_s:,.0f} frames/s ({theirs_s * 1e3:.2f} ms)"
        )
        print(f"max |difference| of joint positions: {max_difference:.2e} m")
        print(f"speedup_vs_smplx={theirs_s / ours_s:.2f}")


if __name__ == "__main__":
    main()
