"""A record of one benchmark run: what it printed, its summary figures and the machine it ran on.

The speed scripts in ``scripts/`` print their figures and end with one summary line of
``name=value`` pairs. Run inside :func:`recorded_run` with ``--out FILE``, a script also writes
that run as JSON (the file is complete or absent), so a speed table on the results page can be
traced to the command, the code, the model and the machine behind it::

    with recorded_run(args.out, "bench_kinematics", argv):
        ...  # print as usual; the last line printed is the summary

The record holds the command line, the summary figures (as numbers), every printed line, the
machine (CPU model, cores, load average before and after, torch version and threads, and a
yardstick: its single-thread matrix-product speed, ``reference_gflops``), the git
commit of the checkout and, for the files or folders passed as ``paths``, their SHA-256 digests
(``both2hands.evaluation.provenance``).
"""

from __future__ import annotations

import io
import math
import os
import platform
import re
import shlex
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager, redirect_stdout
from pathlib import Path
from typing import Any

__all__ = ["machine_info", "parse_summary", "recorded_run", "reference_gflops"]

_REPO_ROOT = Path(__file__).resolve().parents[1]
_PAIR = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)=(\S+)")


def parse_summary(line: str) -> dict[str, float | str | None]:
    """Return the ``name=value`` pairs of a summary line, values as numbers where they parse
    (``None`` for ``nan``: a figure not measured).

    Raises ``ValueError`` when the line is not made of such pairs alone.
    """
    tokens = line.split()
    pairs = [_PAIR.fullmatch(token) for token in tokens]
    if not tokens or not all(pairs):
        raise ValueError(f"not a summary line of name=value pairs: {line!r}")
    summary: dict[str, float | str | None] = {}
    for match in pairs:
        name, value = match.groups()
        try:
            number = float(value)
        except ValueError:
            summary[name] = value
            continue
        summary[name] = number if math.isfinite(number) else None  # JSON has no NaN
    return summary


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _git_commit() -> str | None:
    """Return this checkout's commit, with ``+dirty`` when tracked files differ from it."""
    try:
        commit = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=_REPO_ROOT, capture_output=True, text=True, timeout=10
        )
        if commit.returncode != 0:
            return None
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=_REPO_ROOT,
            capture_output=True,
            text=True,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return commit.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")


def machine_info() -> dict[str, Any]:
    """Return what a timing depends on: CPU, cores, load, Python, torch and its threads."""
    info: dict[str, Any] = {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
    }
    if hasattr(os, "getloadavg"):
        info["load_average"] = [round(value, 2) for value in os.getloadavg()]
    if "torch" in sys.modules:
        torch = sys.modules["torch"]
        info["torch"] = torch.__version__
        info["torch_threads"] = torch.get_num_threads()
    return info


def reference_gflops(size: int = 512, repeats: int = 15) -> float:
    """Return this machine's single-thread float32 matrix-product speed now (GFLOP/s).

    A yardstick recorded beside every benchmark: machines of one kind, and one machine from day
    to day, differ, and figures of two records compare only as far as their yardsticks agree.
    """
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        generator = torch.Generator().manual_seed(0)
        a = torch.randn(size, size, generator=generator)
        b = torch.randn(size, size, generator=generator)
        torch.mm(a, b)  # warm-up
        seconds = []
        for _ in range(repeats):
            start = time.perf_counter()
            torch.mm(a, b)
            seconds.append(time.perf_counter() - start)
    finally:
        torch.set_num_threads(threads)
    seconds.sort()
    return round(2 * size**3 / seconds[len(seconds) // 2] / 1e9, 1)


class _Tee(io.TextIOBase):
    """Write through to a stream and keep a copy of what was written."""

    def __init__(self, stream: Any) -> None:
        self._stream = stream
        self._copy = io.StringIO()

    def write(self, text: str) -> int:
        self._stream.write(text)
        return self._copy.write(text)

    def flush(self) -> None:
        self._stream.flush()

    def lines(self) -> list[str]:
        return self._copy.getvalue().splitlines()


@contextmanager
def recorded_run(
    out: str | Path | None,
    script: str,
    argv: list[str] | None,
    **paths: str | Path | None,
) -> Iterator[None]:
    """Run a benchmark's body; with ``out``, write its record there once the body has finished.

    ``argv``: the arguments the script was given (``None``: ``sys.argv[1:]``). ``paths``: files or
    folders the figures depend on (a model folder, a dataset), recorded with their digests.
    Nothing is written when the body raises.
    """
    if out is None:
        yield
        return
    from both2hands.cli.common import write_json
    from both2hands.evaluation.provenance import provenance

    out = Path(out)
    arguments = list(sys.argv[1:] if argv is None else argv)
    before = machine_info()
    started = time.time()
    tee = _Tee(sys.stdout)
    with redirect_stdout(tee):
        yield
    lines = tee.lines()
    if not lines:
        raise ValueError(f"{script}: the benchmark printed nothing, so {out} was not written.")
    after = machine_info()
    machine = {
        **after,
        "load_average_before": before.get("load_average"),
        "reference_gflops": reference_gflops(),
    }
    record = {
        "script": f"scripts/{script}.py",
        "command": shlex.join(["python", f"scripts/{script}.py", *arguments]),
        "summary": parse_summary(lines[-1]),
        "output": lines,
        "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(started)),
        "seconds": round(time.time() - started, 1),
        "machine": machine,
        "commit": _git_commit(),
        "provenance": provenance(**paths),
    }
    write_json(out, record)
    print(f"record written to {out}", file=sys.stderr)
