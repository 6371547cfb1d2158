"""Compare two evaluation-protocol JSONs replication by replication: one row's metrics in both,
and their paired difference (candidate − baseline) with its Student-t 95 % interval.

Usage: python scripts/compare_protocols.py BASELINE.json CANDIDATE.json [--row both2hands]
    [--metrics r_precision_top3 fid ...] [--out comparison.json]

Both files come from ``both2hands evaluate --data ... --out`` with the same settings on the same
data (their ``config`` and data digest must agree): replication k of each then drew the same
texts, batches and noise, so the difference of the two models' scores in replication k carries
none of that draw's luck, and the paired interval is the narrow one. A difference is "within
noise" when its interval holds zero.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from both2hands.evaluation.metrics import mean_ci95

DEFAULT_METRICS = (
    "r_precision_top1",
    "r_precision_top3",
    "fid",
    "mm_dist",
    "gesture_accuracy",
    "jerk_ratio",
)


def _load(path: Path) -> dict:
    try:
        document = json.loads(path.read_text())
        document["config"], document["rows"]
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise SystemExit(
            f"{path}: not a protocol JSON of `both2hands evaluate --out` ({error!r})."
        ) from None
    if not isinstance(document.get("replication_values"), list):
        raise SystemExit(
            f"{path}: has no 'replication_values' (written by an older both2hands); "
            "run the protocol again to compare it replication by replication."
        )
    return document


def _data_digest(document: dict) -> str | None:
    return document.get("provenance", {}).get("data", {}).get("sha256")


def compare(
    baseline: Path, candidate: Path, row: str = "both2hands", metrics: tuple[str, ...] = ()
) -> dict[str, dict[str, float | int | None]]:
    """Return ``{metric: {"n", "baseline", "candidate", "difference", "interval"}}`` for
    ``row``, paired by replication (``interval`` is None for a single replication)."""
    first, second = _load(baseline), _load(candidate)
    if first["config"] != second["config"]:
        differing = sorted(
            key
            for key in set(first["config"]) | set(second["config"])
            if first["config"].get(key) != second["config"].get(key)
        )
        raise SystemExit(
            f"{baseline} and {candidate} were run with different settings ({', '.join(differing)}): "
            "compare runs of the same command on another model."
        )
    if _data_digest(first) != _data_digest(second):
        raise SystemExit(
            f"{baseline} and {candidate} scored different data (digests {_data_digest(first)} "
            f"and {_data_digest(second)})."
        )
    result = {}
    for metric in metrics or DEFAULT_METRICS:
        pairs = []
        for k, (a, b) in enumerate(
            zip(first["replication_values"], second["replication_values"], strict=True)
        ):
            try:
                pairs.append((float(a[row][metric]), float(b[row][metric])))
            except KeyError:
                raise SystemExit(
                    f"replication {k}: row {row!r} or metric {metric!r} is missing "
                    f"(rows: {sorted(a)})."
                ) from None
        mean, interval = mean_ci95([b - a for a, b in pairs])
        result[metric] = {
            "n": len(pairs),
            "baseline": sum(a for a, _ in pairs) / len(pairs),
            "candidate": sum(b for _, b in pairs) / len(pairs),
            "difference": mean,
            "interval": interval,
        }
    return result


def _verdict(figures: dict) -> str:
    if figures["interval"] is None:
        return "one replication"
    if abs(figures["difference"]) <= figures["interval"]:
        return "within noise"
    return ("higher" if figures["difference"] > 0 else "lower") + " beyond noise"


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("baseline", type=Path)
    parser.add_argument("candidate", type=Path)
    parser.add_argument("--row", default="both2hands", help="the row to compare (default: blended)")
    parser.add_argument(
        "--metrics", nargs="+", default=list(DEFAULT_METRICS), help="the metrics to compare"
    )
    parser.add_argument("--out", type=Path, default=None, help="also write the figures as JSON")
    args = parser.parse_args(argv)
    result = compare(args.baseline, args.candidate, args.row, tuple(args.metrics))
    print(f"baseline {args.baseline}, candidate {args.candidate}, row {args.row}")
    for metric, figures in result.items():
        interval = "" if figures["interval"] is None else f" ± {figures['interval']:.3f}"
        print(
            f"{metric}: n={figures['n']} {figures['baseline']:.3f} -> {figures['candidate']:.3f}, "
            f"paired {figures['difference']:+.3f}{interval} ({_verdict(figures)})"
        )
    if args.out is not None:
        args.out.write_text(json.dumps(result, indent=2) + "\n")
        print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
