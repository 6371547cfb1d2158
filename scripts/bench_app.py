"""Print the web app's seconds per request, from submit to result, and their parts.

Loads the model once (not timed per request), serves the app on a free localhost port, sends
one warm-up request and then ``--repeats`` requests with ``gradio_client`` (a prompt and the
example body as the page's "example body" choice, or another file as an upload; the default
sampler and guidance), and prints for each the client's seconds from submit to
result beside the handler's own parts as the page shows them (body, encode, sample, convert, npz,
bvh) and the rest (queue, transfer, Gradio's file handling). Then times the steps the page
chains after the result: the 3D view (GLB), the PNG strip and the MP4 animation. The last line
reads `submit_to_result_s=<median> handler_s=<median> overhead_s=<median> view3d_s=<s>
strip_s=<s> animation_s=<s>`.

Usage: python scripts/bench_app.py [--checkpoint DIR] [--body examples/body.npz] [--repeats 5] [--out record.json]
    [--prompt "make a fist with both hands"] [--no-animation]   # skip the 3D view, strip and MP4 steps

``--out FILE`` also writes the run as JSON: the command, every printed line, the last line's
figures and the machine (``both2hands.benchmarking``).
"""

from __future__ import annotations

import argparse
import re
import socket
import statistics
import tempfile
import time
from pathlib import Path

import torch

from both2hands.app import EXAMPLE_BODY, serve
from both2hands.benchmarking import recorded_run
from both2hands.motion import load_motion
from both2hands.pipeline import DEFAULT_MODEL_PATH, Both2HandsPipeline

PART = re.compile(r"(\w+) (\d+(?:\.\d+)?) s")
TOTAL = re.compile(r"^\*\*(\d+(?:\.\d+)?) s\*\*")


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def _handler_seconds(status: str) -> tuple[float, dict[str, float]]:
    """Return the handler's total and its parts from the status line the page shows."""
    total = float(TOTAL.match(status)[1])
    return total, {name: float(value) for name, value in PART.findall(status.split(":", 1)[1])}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=None, help="default: the shipped model")
    parser.add_argument("--body", type=Path, default=EXAMPLE_BODY)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--prompt", default="make a fist with both hands")
    parser.add_argument("--no-animation", action="store_true")
    parser.add_argument(
        "--out", type=Path, default=None, help="also write this run's record as JSON"
    )
    args = parser.parse_args(argv)
    with recorded_run(args.out, "bench_app", argv, model=args.checkpoint or DEFAULT_MODEL_PATH):
        from gradio_client import Client, handle_file

        clock = time.perf_counter()
        pipe = Both2HandsPipeline.from_pretrained(args.checkpoint)
        load = time.perf_counter() - clock
        body = load_motion(args.body)
        print(
            f"model {args.checkpoint or 'shipped default'} loaded in {load:.2f} s; body {args.body.name}: "
            f"{body.num_frames} frames ({body.duration:.1f} s); torch threads={torch.get_num_threads()}"
        )
        guidance = pipe.model.config.guidance
        if args.body.resolve() == EXAMPLE_BODY:
            source, upload = "example body", None
        else:
            source, upload = "upload", handle_file(str(args.body))
        inputs = (args.prompt, source, upload, 0, 2, 1, 0, guidance, "dpm", 0)
        with (
            serve(pipe, port=_free_port(), quiet=True) as served,
            tempfile.TemporaryDirectory() as down,
        ):
            client = Client(served.url, download_files=down, verbose=False)
            client.predict(*inputs, api_name="/generate")  # warm-up: first-call allocations
            rows = []
            for repeat in range(args.repeats):
                clock = time.perf_counter()
                status, _ = client.predict(*inputs, api_name="/generate")
                seconds = time.perf_counter() - clock
                handler, parts = _handler_seconds(status)
                rows.append((seconds, handler, seconds - handler))
                shown = ", ".join(f"{name} {value:.2f}" for name, value in parts.items())
                print(
                    f"request {repeat}: submit_to_result {seconds:.2f} s = handler {handler:.2f} s "
                    f"({shown}) + overhead {seconds - handler:.2f} s"
                )
            previews = {"view3d": float("nan"), "strip": float("nan"), "animation": float("nan")}
            if not args.no_animation:
                for step, endpoint in (
                    ("view3d", "/view3d"),
                    ("strip", "/strip"),
                    ("animation", "/animate"),
                ):
                    clock = time.perf_counter()
                    client.predict(status, api_name=endpoint)
                    previews[step] = time.perf_counter() - clock
                    print(f"{step} (a chained step after the result): {previews[step]:.2f} s")
        medians = [statistics.median(column) for column in zip(*rows, strict=True)]
        print(
            f"submit_to_result_s={medians[0]:.3f} handler_s={medians[1]:.3f} "
            f"overhead_s={medians[2]:.3f} view3d_s={previews['view3d']:.3f} "
            f"strip_s={previews['strip']:.3f} "
            f"animation_s={previews['animation']:.3f}"
        )


if __name__ == "__main__":
    main()
