"""Measure a model's gesture gate (default: the shipped model): is each hand's request met?

The same as ``both2hands evaluate --gate`` with ``--data data/synthetic`` by default; every
option is that command's (``--checkpoint``, ``--max-clips``, ``--sampler``, ``--num-steps``,
``--guidance``, ``--precision``, ``--seed``, ``--body-branch diffusion|bilateral|none``,
``--gate-body``, ``--out``). See ``both2hands.evaluation.gate`` for what is scored.

Usage: python scripts/check_gestures.py [--checkpoint DIR] [--data data/synthetic] [--out gate.json]

``--body-branch none`` generates from the text alone, projected onto each clip's body (no
blending): a diagnosis of the text branch, not the gate.
"""

from __future__ import annotations

import sys

from both2hands import cli


def main(argv: list[str] | None = None) -> int:
    """Run ``both2hands evaluate --gate`` with ``argv`` (data/synthetic unless ``--data``)."""
    argv = sys.argv[1:] if argv is None else argv
    data = [] if "--data" in argv else ["--data", "data/synthetic"]
    return cli.main(["evaluate", "--gate", *data, *argv])


if __name__ == "__main__":
    sys.exit(main())
