"""Compare two gesture-gate JSONs request by request: each split's gate, shape only and sequence
for both, and their paired difference with its 95 % interval.

Usage: python scripts/compare_gates.py BASELINE.json CANDIDATE.json [--row generated]
    [--out comparison.json]

Both files come from ``both2hands evaluate --gate ... --out`` on the same data (the requests are
matched by clip, hand and program; a split or request in only one file is an error). A
difference is "within noise" when its interval holds zero; the interval is the normal one,
1.96 standard errors of the mean of the per-request differences.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import numpy as np

Z_95 = 1.959963984540054
METRICS = ("gate", "shape_only", "sequence")


def _outcomes(detail: dict, row: str, path: Path) -> dict[str, float | None]:
    """Return one request's 0/1 outcome per metric (None: shape only has no target)."""
    try:
        answer = detail["rows"][row]
    except KeyError:
        rows = sorted(detail.get("rows", {}))
        raise SystemExit(f"{path}: a request has no row {row!r} (rows: {rows}).") from None
    target = detail["target"]
    return {
        "gate": float(answer["met"]),
        "shape_only": None if target is None else float(answer["shape"] == target),
        "sequence": float(list(answer["sequence"]) == list(detail["wanted"])),
    }


def _requests(path: Path, row: str) -> dict[str, dict[tuple, dict[str, float | None]]]:
    """Return each split's requests of a gate JSON, keyed by (clip, hand, program)."""
    try:
        data = json.loads(path.read_text())
        splits = data["splits"]
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise SystemExit(
            f"{path}: not a gate JSON of `both2hands evaluate --gate` ({error!r})."
        ) from None
    out = {}
    for name, split in splits.items():
        if "details" not in split:
            raise SystemExit(f"{path}: split {name!r} has no per-request 'details'.")
        out[name] = {
            (d["clip"], d["hand"], d["program"]): _outcomes(d, row, path) for d in split["details"]
        }
    return out


def paired(baseline: list[float], candidate: list[float]) -> dict[str, float]:
    """Return both means, the mean paired difference (candidate − baseline) and its 95 %
    half-width, over paired 0/1 outcomes."""
    a, b = np.asarray(baseline, dtype=np.float64), np.asarray(candidate, dtype=np.float64)
    difference = b - a
    spread = float(difference.std(ddof=1)) if difference.size > 1 else math.nan
    return {
        "n": int(difference.size),
        "baseline": float(a.mean()),
        "candidate": float(b.mean()),
        "difference": float(difference.mean()),
        "interval": Z_95 * spread / math.sqrt(difference.size),
    }


def compare(baseline: Path, candidate: Path, row: str = "generated") -> dict[str, dict]:
    """Return, per split, each metric's paired comparison of ``candidate`` against ``baseline``."""
    first, second = _requests(baseline, row), _requests(candidate, row)
    if set(first) != set(second):
        raise SystemExit(
            f"{baseline} has splits {sorted(first)}, {candidate} has {sorted(second)}: "
            "compare gate files of the same splits."
        )
    result = {}
    for split in first:
        if set(first[split]) != set(second[split]):
            raise SystemExit(
                f"split {split!r}: the two files' requests differ (different data or "
                f"--max-clips): {len(first[split])} against {len(second[split])}."
            )
        keys = sorted(first[split])
        result[split] = {}
        for metric in METRICS:
            pairs = [
                (first[split][k][metric], second[split][k][metric])
                for k in keys
                if first[split][k][metric] is not None
            ]
            result[split][metric] = paired([p[0] for p in pairs], [p[1] for p in pairs])
    return result


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("baseline", type=Path)
    parser.add_argument("candidate", type=Path)
    parser.add_argument(
        "--row", default="generated", help="the row to compare (default: the model's)"
    )
    parser.add_argument("--out", type=Path, default=None, help="also write the figures as JSON")
    args = parser.parse_args(argv)
    result = compare(args.baseline, args.candidate, args.row)
    print(f"baseline {args.baseline}, candidate {args.candidate}, row {args.row}")
    for split, metrics in result.items():
        for metric, figures in metrics.items():
            verdict = (
                "within noise"
                if abs(figures["difference"]) <= figures["interval"]
                else ("higher" if figures["difference"] > 0 else "lower") + " beyond noise"
            )
            print(
                f"{split} {metric}: n={figures['n']} {figures['baseline']:.3f} -> "
                f"{figures['candidate']:.3f}, paired {figures['difference']:+.3f} ± "
                f"{figures['interval']:.3f} ({verdict})"
            )
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
