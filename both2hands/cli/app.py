"""``both2hands app``: the web app (Gradio, the optional ``app`` extra) on a local port."""

from __future__ import annotations

import argparse

from both2hands.cli.common import CommandError, add_checkpoint, resolve_device


def register(commands: argparse._SubParsersAction) -> None:
    """Add the ``app`` command to ``commands``."""
    app = commands.add_parser(
        "app",
        help="serve a web page that generates hands for a prompt and a body",
        description="Loads the model once, then serves the page until Ctrl+C. Needs the app "
        "extra: pip install 'both2hands[app]'. Works offline; nothing is kept after it stops.",
    )
    app.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1: this machine only; 0.0.0.0: all)",
    )
    app.add_argument("--port", type=int, default=7860, help="port (default 7860)")
    add_checkpoint(app)
    app.add_argument("--device", choices=("auto", "cpu", "cuda"), default="auto")
    app.add_argument(
        "--max-upload-mb",
        type=float,
        default=100.0,
        help="largest body file a user may upload, in MB (default 100)",
    )
    app.set_defaults(handler=run)


def run(args: argparse.Namespace) -> None:
    if not 0 < args.port < 65536:
        raise CommandError(f"--port must be 1 to 65535, got {args.port}.")
    if not args.max_upload_mb > 0:
        raise CommandError(f"--max-upload-mb must be above 0, got {args.max_upload_mb}.")
    try:
        from both2hands.app import AppLimits, serve
    except ImportError as error:
        raise CommandError(
            f"the web app needs Gradio ({error.name} is missing): pip install 'both2hands[app]'."
        ) from None
    import signal
    import threading

    from both2hands.pipeline import Both2HandsPipeline

    pipe = Both2HandsPipeline.from_pretrained(args.checkpoint, device=resolve_device(args.device))
    limits = AppLimits(max_upload_mb=args.max_upload_mb)
    stop = threading.Event()
    # A service manager's `kill` (SIGTERM) stops it as cleanly as Ctrl+C: the temporary folder goes.
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    with serve(pipe, args.host, args.port, limits, quiet=True) as served:
        print(f"both2hands app: serving {served.url} (Ctrl+C stops it)", flush=True)
        try:
            stop.wait()
        except KeyboardInterrupt:
            pass
    print("both2hands app: stopped", flush=True)
