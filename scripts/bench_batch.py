"""Print the throughput (body frames per second) of generating hands for a whole folder.

Writes ``--files`` AMASS bodies of mixed lengths (slices of examples/body.npz, lengths uniform
in [``--min-frames``, ``--max-frames``], deterministic), then times, each as a fresh command the
way a user runs it (start-up included):
  per-file: ``both2hands generate --body FILE`` once per file, on ``--baseline-files`` of them
            spread over the lengths (a rate, so a subset measures it);
  batch P:  ``both2hands generate --body DIR`` over all files, for each P of ``--processes``
            (P > 1: ``torchrun --nproc_per_node P``).
Every process runs ``--threads`` threads (``OMP_NUM_THREADS``; results are bit-identical for one
thread count per process, whatever the number of processes). It checks that every batch run
wrote the same files, bit for bit, and ends with the line
``batch_fps_P=<frames/s> ... per_file_fps=<frames/s> speedup_P=<ratio> ...``.

Usage: python scripts/bench_batch.py [--files 100] [--processes 1 2] [--baseline-files 10] [--out record.json]
    [--checkpoint MODEL] [--threads N] [--files-per-batch 16] [--workdir DIR]

``--out FILE`` also writes the run as JSON: the command, every printed line, the last line's
figures and the machine (``both2hands.benchmarking``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from both2hands.benchmarking import recorded_run
from both2hands.pipeline import DEFAULT_MODEL_PATH

REPO_ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_BODY = REPO_ROOT / "examples" / "body.npz"
PROMPT = "make a fist"


def write_bodies(folder: Path, count: int, low: int, high: int) -> dict[str, int]:
    """Write ``count`` slices of the example body to ``folder``; return file → frames."""
    example = dict(np.load(EXAMPLE_BODY))
    total = len(example["poses"])
    high = min(high, total)
    rng = np.random.default_rng(0)
    lengths = {}
    folder.mkdir(parents=True, exist_ok=True)
    for index in range(count):
        frames = int(rng.integers(low, high + 1))
        start = int(rng.integers(0, total - frames + 1))
        name = f"clip_{index:04d}.npz"
        np.savez(
            folder / name,
            poses=example["poses"][start : start + frames],
            trans=example["trans"][start : start + frames],
            mocap_framerate=example["mocap_framerate"],
        )
        lengths[name] = frames
    return lengths


def _run(command: list[str], threads: int) -> float:
    """Return the wall seconds of ``command`` run with ``threads`` threads per process."""
    env = {**os.environ, "OMP_NUM_THREADS": str(threads)}
    start = time.perf_counter()
    done = subprocess.run(command, cwd=REPO_ROOT, env=env, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(command)} failed:\n{done.stderr[-3000:]}")
    return seconds


def _same_outputs(first: Path, second: Path) -> bool:
    """Return whether two output folders hold the same .npz files with equal arrays."""
    names = sorted(p.relative_to(first) for p in first.rglob("*.npz"))
    if names != sorted(p.relative_to(second) for p in second.rglob("*.npz")):
        return False
    for name in names:
        with np.load(first / name) as a, np.load(second / name) as b:
            if a.files != b.files or not all(np.array_equal(a[k], b[k]) for k in a.files):
                return False
    return True


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files", type=int, default=100)
    parser.add_argument("--min-frames", type=int, default=30)
    parser.add_argument("--max-frames", type=int, default=296)
    parser.add_argument("--processes", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--baseline-files", type=int, default=10)
    parser.add_argument("--files-per-batch", type=int, default=16)
    parser.add_argument("--threads", type=int, default=1, help="per process (default 1)")
    parser.add_argument("--checkpoint", type=Path, default=None, help="default: the shipped model")
    parser.add_argument("--workdir", type=Path, default=None, help="default: a temporary folder")
    parser.add_argument(
        "--out", type=Path, default=None, help="also write this run's record as JSON"
    )
    args = parser.parse_args(argv)
    model = args.checkpoint or DEFAULT_MODEL_PATH
    with (
        recorded_run(args.out, "bench_batch", argv, model=model),
        tempfile.TemporaryDirectory() as temporary,
    ):
        work = args.workdir or Path(temporary)
        lengths = write_bodies(work / "bodies", args.files, args.min_frames, args.max_frames)
        frames = sum(lengths.values())
        print(
            f"files={args.files} frames={frames} lengths={min(lengths.values())}.."
            f"{max(lengths.values())} threads_per_process={args.threads} "
            f"files_per_batch={args.files_per_batch}"
        )
        common = ["--text", PROMPT, "--quiet"]
        if args.checkpoint is not None:
            common += ["--checkpoint", str(args.checkpoint)]
        by_length = sorted(lengths, key=lengths.get)
        step = max(1, len(by_length) // max(1, args.baseline_files))
        baseline = by_length[::step][: args.baseline_files]
        seconds = 0.0
        (work / "single").mkdir(exist_ok=True)
        for name in baseline:
            command = [sys.executable, "-m", "both2hands", "generate"]
            command += ["--body", str(work / "bodies" / name), "--out", str(work / "single" / name)]
            seconds += _run([*command, *common], args.threads)
        per_file = sum(lengths[name] for name in baseline) / seconds
        print(
            f"per-file generate: {len(baseline)} files, {seconds / len(baseline):.2f} s/file, "
            f"{per_file:.1f} frames/s"
        )
        rates, outputs = {}, []
        for processes in args.processes:
            out = work / f"batch_{processes}"
            launcher = [sys.executable, "-m", "both2hands"]
            if processes > 1:
                torchrun = Path(sys.executable).with_name("torchrun")
                launcher = [str(torchrun), "--standalone", "--nproc_per_node", str(processes)]
                launcher += ["-m", "both2hands"]
            command = [*launcher, "generate", "--body", str(work / "bodies"), "--out", str(out)]
            command += ["--files-per-batch", str(args.files_per_batch), *common]
            seconds = _run(command, args.threads)
            rates[processes] = frames / seconds
            outputs.append(out)
            print(
                f"batch, {processes} process(es): {seconds:.1f} s, {rates[processes]:.1f} frames/s, "
                f"{rates[processes] / per_file:.2f}x per-file"
            )
        same = all(_same_outputs(outputs[0], out) for out in outputs[1:])
        print(f"batch outputs identical across process counts: {'yes' if same else 'NO'}")
        summary = [f"batch_fps_{p}={rate:.3f}" for p, rate in rates.items()]
        summary.append(f"per_file_fps={per_file:.3f}")
        summary += [f"speedup_{p}={rate / per_file:.3f}" for p, rate in rates.items()]
        print(" ".join(summary))


if __name__ == "__main__":
    main()
