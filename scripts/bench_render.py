"""Print the seconds to write a preview of a 300-frame motion: GIF, MP4 and the PNG strip (medians).

Each format is written ``--runs`` times in a fresh process (imports and motion excluded from
the figure); beside the wall time it prints the CPU time of that process and of the processes it
started (a GIF's drawing workers, MP4's ffmpeg), which a busy shared machine inflates less. With ``--old CHECKOUT`` (a second checkout, e.g. ``git worktree add /tmp/old HEAD``)
the old renderer runs alternately with this one, so both see the same machine load, and the last
line gives the ratios.

Usage: python scripts/bench_render.py [--runs 3] [--frames 300] [--old /tmp/old] [--formats gif,png]
       [--out record.json]

``--out FILE`` also writes the run as JSON: the command, every printed line, the last line's
figures and the machine (``both2hands.benchmarking``).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from both2hands.benchmarking import recorded_run

REPO_ROOT = Path(__file__).resolve().parents[1]
_PROGRAM = """
import os, sys, time
from both2hands.motion.demo import demo_motion
from both2hands.render import render_motion
def cpu():
    times = os.times()  # this process and its children (reaped)
    return times.user + times.system + times.children_user + times.children_system
motion = demo_motion(num_frames=int(sys.argv[1]))
start, used = time.perf_counter(), cpu()
render_motion(motion, sys.argv[2])
print(time.perf_counter() - start, cpu() - used)
"""


def _seconds(checkout: Path, frames: int, out: Path) -> tuple[float, float]:
    """Return the wall and CPU seconds one fresh process from ``checkout`` takes to write ``out``."""
    result = subprocess.run(
        [sys.executable, "-c", _PROGRAM, str(frames), str(out)],
        cwd=checkout,
        capture_output=True,
        text=True,
    )
    if result.returncode != 0:
        raise SystemExit(f"rendering {out.name} in {checkout} failed:\n{result.stderr[-2000:]}")
    wall, cpu = result.stdout.split()[-2:]
    return float(wall), float(cpu)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--frames", type=int, default=300)
    parser.add_argument("--old", type=Path, default=None, help="a checkout of the old code")
    parser.add_argument("--formats", default="gif,mp4,png", help="comma-separated suffixes")
    parser.add_argument(
        "--out", type=Path, default=None, help="also write this run's record as JSON"
    )
    args = parser.parse_args(argv)
    with recorded_run(args.out, "bench_render", argv):
        checkouts = {"new": REPO_ROOT}
        if args.old is not None:
            checkouts["old"] = args.old.resolve()
        formats = [name.strip().lstrip(".") for name in args.formats.split(",") if name.strip()]
        times: dict[tuple[str, str], list[tuple[float, float]]] = {}
        with tempfile.TemporaryDirectory() as folder:
            for _ in range(args.runs):
                for suffix in formats:
                    for name, checkout in checkouts.items():
                        out = Path(folder) / f"{name}.{suffix}"
                        times.setdefault((name, suffix), []).append(
                            _seconds(checkout, args.frames, out)
                        )
        print(
            f"motion: demo_motion({args.frames} frames at 30 fps); OMP_NUM_THREADS="
            f"{os.environ.get('OMP_NUM_THREADS', 'unset')}, load average {os.getloadavg()[0]:.2f}"
        )
        medians = {
            key: statistics.median(wall for wall, _ in values) for key, values in times.items()
        }
        cpu = {key: statistics.median(c for _, c in values) for key, values in times.items()}
        for name, checkout in checkouts.items():
            row = ", ".join(
                f"{suffix} {medians[name, suffix]:.2f} s (cpu {cpu[name, suffix]:.2f} s)"
                for suffix in formats
            )
            print(f"{name} ({checkout}), median of {args.runs}: {row}")
        summary = [f"{suffix}_s={medians['new', suffix]:.3f}" for suffix in formats]
        if "old" in checkouts:
            summary += [
                f"{suffix}_speedup={medians['old', suffix] / medians['new', suffix]:.1f}"
                for suffix in formats
            ]
        print(" ".join(summary))


if __name__ == "__main__":
    main()
