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


def _check_address(host: str, port: int) -> None:
    """Refuse, before the model is loaded, an address this machine cannot listen on."""
    import socket

    with socket.socket() as probe:
        probe.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            probe.bind((host, port))
        except OSError as error:
            raise CommandError(
                f"--host {host} --port {port}: cannot listen there ({error.strerror or error}); "
                "pick another --port, or --host 127.0.0.1."
            ) from None


def run(args: argparse.Namespace) -> None:
    if not 0 < args.port < 65536:
        raise CommandError(f"--port must be 1 to 65535, got {args.port}.")
    if not args.max_upload_mb > 0:
        raise CommandError(f"--max-upload-mb must be above 0, got {args.max_upload_mb}.")
    _check_address(args.host, args.port)
    import contextlib
    import os
    import shutil
    import signal
    import tempfile
    import threading
    from pathlib import Path

    # Gradio reads its temporary folder once at import: point it into ours before that.
    root = Path(tempfile.mkdtemp(prefix="both2hands-app-"))
    previous = os.environ.get("GRADIO_TEMP_DIR")
    os.environ["GRADIO_TEMP_DIR"] = str(root / "gradio")
    try:
        try:
            from both2hands.app import AppLimits, serve
        except ImportError as error:
            raise CommandError(
                f"the web app needs the app extra ({error.name} is missing): "
                "pip install 'both2hands[app]'."
            ) from None
        from both2hands.pipeline import Both2HandsPipeline

        device = resolve_device(args.device)
        pipe = Both2HandsPipeline.from_pretrained(args.checkpoint, device=device)
        limits = AppLimits(max_upload_mb=args.max_upload_mb)
        stop = threading.Event()
        # A service manager's `kill` (SIGTERM) stops it as cleanly as Ctrl+C does.
        signal.signal(signal.SIGTERM, lambda *_: stop.set())
        with serve(pipe, args.host, args.port, limits, quiet=True, folder=root) as served:
            print(f"both2hands app: serving {served.url} (Ctrl+C stops it)", flush=True)
            with contextlib.suppress(KeyboardInterrupt):  # Ctrl+C: leave the block, clean up
                stop.wait()
        print("both2hands app: stopped", flush=True)
    finally:
        shutil.rmtree(root, ignore_errors=True)
        if previous is None:
            os.environ.pop("GRADIO_TEMP_DIR", None)
        else:
            os.environ["GRADIO_TEMP_DIR"] = previous
