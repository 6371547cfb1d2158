"""Print the wall time of a whole ``both2hands generate`` command and of its parts (medians).

Each run is a fresh process (imports included), as a user starts it. With ``--old CHECKOUT`` (a
second checkout of the project, e.g. ``git worktree add /tmp/old HEAD``) the same command runs
from that checkout too, alternating with this one, so both see the same machine load; the last
line then gives the ratio. Each turn also times ``python -c "import torch"`` alone: the floor
under the command's start-up on this machine at that moment. ``--render x.gif`` adds a preview to the command.

Usage: python scripts/bench_generate.py [--runs 5] [--old /tmp/old] [--render /tmp/x.gif]
       [--out record.json]

``--out FILE`` also writes the run as JSON: the command, every printed line, the last line's
figures and the machine (``both2hands.benchmarking``).
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from both2hands.benchmarking import recorded_run
from both2hands.pipeline import DEFAULT_MODEL_PATH

REPO_ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_BODY = REPO_ROOT / "examples" / "body.npz"
_TIMING = re.compile(r"(\w+) ([0-9.]+) s")


def _run_once(checkout: Path, arguments: list[str]) -> tuple[float, dict[str, float]]:
    """Return the wall seconds of one command run from ``checkout`` and its printed timings."""
    # -m from the checkout's root: its own package comes first on sys.path.
    command = [sys.executable, "-m", "both2hands", *arguments]
    start = time.perf_counter()
    result = subprocess.run(
        command, cwd=checkout, capture_output=True, text=True, env=dict(os.environ)
    )
    wall = time.perf_counter() - start
    if result.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed in {checkout}:\n{result.stderr[-2000:]}")
    line = next((line for line in result.stdout.splitlines() if line.startswith("timings: ")), "")
    return wall, {name: float(seconds) for name, seconds in _TIMING.findall(line)}


def _import_torch_seconds() -> float:
    """Return the wall seconds of a fresh ``python -c "import torch"``."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import torch"], check=True, env=dict(os.environ))
    return time.perf_counter() - start


def _summary(runs: list[tuple[float, dict[str, float]]]) -> tuple[float, str]:
    """Return the median wall time and a line of the median parts (the rest: start-up)."""
    wall = statistics.median(run[0] for run in runs)
    names = list(runs[0][1])
    parts = {name: statistics.median(run[1].get(name, 0.0) for run in runs) for name in names}
    startup = statistics.median(run[0] - sum(run[1].values()) for run in runs)
    text = ", ".join(f"{name} {seconds:.2f}" for name, seconds in parts.items())
    return wall, f"wall {wall:.2f} s (start-up and imports {startup:.2f}, {text})"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5, help="runs of each command (default 5)")
    parser.add_argument("--old", type=Path, default=None, help="a checkout of the old code")
    parser.add_argument("--body", type=Path, default=EXAMPLE_BODY)
    parser.add_argument("--text", default="make a fist")
    parser.add_argument("--render", type=Path, default=None, help="also write this preview")
    parser.add_argument("--checkpoint", type=Path, default=None, help="model folder")
    parser.add_argument(
        "--out", type=Path, default=None, help="also write this run's record as JSON"
    )
    args = parser.parse_args(argv)
    with recorded_run(
        args.out, "bench_generate", argv, model=args.checkpoint or DEFAULT_MODEL_PATH
    ):
        with tempfile.TemporaryDirectory() as folder:
            arguments = ["generate", "--text", args.text, "--body", str(args.body.resolve())]
            arguments += ["--out", str(Path(folder) / "hands.npz"), "--verbose", "--quiet"]
            if args.render is not None:
                arguments += ["--render", str(args.render.resolve())]
            if args.checkpoint is not None:
                arguments += ["--checkpoint", str(args.checkpoint.resolve())]
            checkouts = {"new": REPO_ROOT}
            if args.old is not None:
                checkouts["old"] = args.old.resolve()
            runs: dict[str, list] = {name: [] for name in checkouts}
            floor = []  # `import torch` alone, in the same turns: what the command cannot beat
            for _ in range(args.runs):
                for name, checkout in checkouts.items():
                    runs[name].append(_run_once(checkout, arguments))
                floor.append(_import_torch_seconds())

        print(f"command: both2hands {' '.join(arguments)}")
        print(
            f"threads: OMP_NUM_THREADS={os.environ.get('OMP_NUM_THREADS', 'unset')}, "
            f"cpus={os.cpu_count()}, load average {os.getloadavg()[0]:.2f}"
        )
        walls = {}
        for name, checkout in checkouts.items():
            walls[name], line = _summary(runs[name])
            print(f"{name} ({checkout}), median of {args.runs}: {line}")
        torch_s = statistics.median(floor)
        print(f"python -c 'import torch' alone, median of {args.runs}: {torch_s:.2f} s")
        summary = f"generate_s={walls['new']:.2f}"
        if "old" in walls:
            summary += f" old_s={walls['old']:.2f} speedup={walls['old'] / walls['new']:.2f}"
        print(f"{summary} import_torch_s={torch_s:.2f}")


if __name__ == "__main__":
    main()
