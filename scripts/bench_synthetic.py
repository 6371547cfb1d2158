"""Time writing a synthetic dataset (default: 5,000 clips of 150 frames) and print the figure.

    python scripts/bench_synthetic.py                       # the issue's benchmark
    python scripts/bench_synthetic.py --clips 2000 --min-frames 60 --max-frames 300 --stats

``--stats`` also prints the dataset's statistics (``dataset_statistics``) as JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

from both2hands.motion.synthetic import SynthConfig, write_dataset
from both2hands.motion.synthetic.stats import dataset_statistics


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--clips", type=int, default=5000)
    parser.add_argument("--min-frames", type=int, default=150)
    parser.add_argument("--max-frames", type=int, default=150)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--stats", action="store_true", help="print the dataset's statistics")
    args = parser.parse_args(argv)
    config = SynthConfig(min_frames=args.min_frames, max_frames=args.max_frames)
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch) / "synthetic"
        started = time.perf_counter()
        write_dataset(out, num_clips=args.clips, seed=args.seed, config=config)
        seconds = time.perf_counter() - started
        size = sum(path.stat().st_size for path in out.iterdir())
        print(
            f"wrote {args.clips} clips of {args.min_frames}-{args.max_frames} frames "
            f"in {seconds:.1f} s ({size / 2**20:.0f} MiB, {os.cpu_count()} CPUs)"
        )
        if args.stats:
            print(json.dumps(dataset_statistics(out), indent=1))


if __name__ == "__main__":
    main()
