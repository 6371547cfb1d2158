"""Drive the web app in headless Chromium and save a screenshot of the result.

Starts ``both2hands app`` (in this process) on a free localhost port, opens the page in the
system's Chromium through playwright, types a prompt, keeps the example body, presses Generate,
waits for the result (the status line with its time, the npz and BVH downloads), then for the
steps chained after it (the 3D view and its GLB, the frame strip, the MP4 animation), checks each
is on the page and that the 3D view moves (two pictures of it differ), and writes a screenshot
of the whole page. Prints the seconds from the click to the result, to the 3D view and to the
animation, as the browser saw them.

The browser comes from the system's package manager, never a downloaded browser build: where no
``chromium`` (or ``chromium-browser``, ``google-chrome``) is on PATH, the script runs
``apt-get install -y chromium`` (as root; ``--no-install`` turns that off).

Usage: python scripts/app_browser_test.py [--checkpoint DIR] [--out docs/images/app.png]
    [--prompt "make a fist with both hands"] [--browser PATH] [--no-install] [--timeout 180]
    [--still-frames N]   # a still body of N frames instead of the example body
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

BROWSERS = ("chromium", "chromium-browser", "google-chrome")
DEFAULT_OUT = Path(__file__).resolve().parents[1] / "docs" / "images" / "app.png"


def find_browser() -> str | None:
    """Return the path of a Chromium on PATH, or None."""
    return next((found for name in BROWSERS if (found := shutil.which(name))), None)


def install_browser() -> str | None:
    """Install Chromium with apt-get (root only); return its path, or None where that failed."""
    if shutil.which("apt-get") is None or os.geteuid() != 0:
        return None
    environment = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    for command in (["apt-get", "update"], ["apt-get", "install", "-y", "chromium"]):
        if subprocess.run(command, env=environment, check=False).returncode != 0:
            return None
    return find_browser()


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def drive(
    url: str, browser: str, prompt: str, out: Path, timeout_s: float, still_frames: int | None
) -> tuple[dict[str, float], bool]:
    """Return the browser-side seconds of one request on the page at ``url`` and whether the 3D
    view moves; save the screenshot ``out``.

    ``still_frames``: use a still body of that many frames instead of the example body.
    """
    from playwright.sync_api import expect, sync_playwright

    limit = timeout_s * 1000
    with sync_playwright() as playwright:
        chromium = playwright.chromium.launch(
            executable_path=browser, headless=True, args=["--no-sandbox"]
        )
        page = chromium.new_page(viewport={"width": 1400, "height": 1000})
        clock = time.perf_counter()
        page.goto(url, timeout=limit)
        prompt_box = page.locator("#prompt textarea")
        prompt_box.wait_for(timeout=limit)
        loaded = time.perf_counter() - clock
        prompt_box.fill(prompt)
        if still_frames is not None:
            page.get_by_label("still body").check()
            frames_box = page.get_by_label("Still body frames", exact=False)
            frames_box.wait_for(timeout=limit)
            frames_box.fill(str(still_frames))
        clock = time.perf_counter()
        page.locator("#generate").click()
        expect(page.locator("#status")).to_contain_text("sample(s) of", timeout=limit)
        result = time.perf_counter() - clock
        expect(page.locator("#view3d canvas")).to_be_visible(timeout=limit)
        expect(page.locator('#downloads a[href$="/hands.glb"]')).to_be_visible(timeout=limit)
        viewed = time.perf_counter() - clock
        canvas = page.locator("#view3d canvas")
        # The viewer plays the GLB's animation: two pictures of it differ. On a busy machine the
        # viewer may still be loading, so look a few times before saying it does not move.
        page.wait_for_timeout(500)
        before, moving = canvas.screenshot(), False
        for _ in range(10):
            page.wait_for_timeout(700)
            if canvas.screenshot() != before:
                moving = True
                break
        expect(page.locator("#strip img")).to_be_visible(timeout=limit)
        expect(page.locator('#downloads a[href$="/hands.npz"]')).to_be_visible(timeout=limit)
        expect(page.locator('#downloads a[href$="/hands.bvh"]')).to_be_visible(timeout=limit)
        expect(page.locator("#status")).to_contain_text("animation", timeout=limit)
        expect(page.locator("#video video")).to_be_visible(timeout=limit)
        animated = time.perf_counter() - clock
        page.wait_for_timeout(1500)  # a few frames into the looping video
        out.parent.mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(out), full_page=True)
        chromium.close()
    return {
        "page_load_s": loaded,
        "click_to_result_s": result,
        "click_to_3d_view_s": viewed,
        "click_to_animation_s": animated,
    }, moving


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, default=None, help="default: the shipped model")
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT)
    parser.add_argument("--prompt", default="make a fist with both hands")
    parser.add_argument("--browser", default=None, help="Chromium executable (default: on PATH)")
    parser.add_argument("--no-install", action="store_true", help="never run apt-get")
    parser.add_argument("--timeout", type=float, default=180.0, help="seconds per page step")
    parser.add_argument(
        "--still-frames", type=int, default=None, help="a still body of N frames, not the example"
    )
    args = parser.parse_args(argv)

    browser = args.browser or find_browser() or (None if args.no_install else install_browser())
    if browser is None:
        print("no Chromium found: apt-get install -y chromium", file=sys.stderr)
        return 2

    from both2hands.app import serve
    from both2hands.pipeline import Both2HandsPipeline

    pipe = Both2HandsPipeline.from_pretrained(args.checkpoint)
    with serve(pipe, port=_free_port(), quiet=True) as served:
        timings, moving = drive(
            served.url, browser, args.prompt, args.out, args.timeout, args.still_frames
        )
    print(f"browser: {browser}")
    print(" ".join(f"{name}={seconds:.2f}" for name, seconds in timings.items()))
    print(f"3d_view_moves={moving}")
    if not moving:
        print(
            "error: the 3D view did not move; the GLB's animation is not playing", file=sys.stderr
        )
        return 1
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
