"""The web app's scripts at a tiny size: the benchmark (scripts/bench_app.py) and the browser
test (scripts/app_browser_test.py, skipped where no Chromium is installed)."""

from __future__ import annotations

import re

import pytest

pytest.importorskip("gradio", reason="the web app needs the app extra (pip install -e .[app])")
pytest.importorskip("gradio_client", reason="the app scripts need gradio_client")

from both2hands.motion import save_amass
from both2hands.pipeline import neutral_body

pytestmark = [
    pytest.mark.filterwarnings("ignore::DeprecationWarning:gradio.queueing"),
    pytest.mark.filterwarnings("ignore:.*the body is Y-up:UserWarning"),  # the still test body
]
SECONDS = r"(\d+\.\d+)"


def test_bench_app_prints_each_request_as_its_parts(
    load_script, tiny_model_folder, tmp_path, capsys
) -> None:
    body = tmp_path / "short.npz"
    save_amass(body, neutral_body(10))
    argv = ["--checkpoint", str(tiny_model_folder), "--body", str(body), "--repeats", "2"]
    load_script("bench_app").main(argv)
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("model ") and "short.npz: 10 frames (0.3 s)" in lines[0]
    requests = [line for line in lines if line.startswith("request ")]
    assert len(requests) == 2
    for line in requests:
        match = re.match(
            rf"request \d: submit_to_result {SECONDS} s = handler {SECONDS} s \((.*)\) "
            rf"\+ overhead (-?\d+\.\d+) s$",
            line,
        )
        total, handler, parts, overhead = match.groups()
        names = [part.split()[0] for part in parts.split(", ")]
        assert names == ["body", "encode", "sample", "convert", "npz", "bvh"]
        assert float(total) == pytest.approx(float(handler) + float(overhead), abs=0.011)
    summary = re.fullmatch(
        rf"submit_to_result_s={SECONDS} handler_s={SECONDS} overhead_s=(-?\d+\.\d+) "
        rf"view3d_s={SECONDS} strip_s={SECONDS} animation_s={SECONDS}",
        lines[-1],
    )
    assert summary is not None and all(float(summary[k]) > 0 for k in (4, 5, 6))
    assert any(line.startswith("animation (a chained step after the result): ") for line in lines)


def test_browser_script_clicks_generate_and_saves_a_screenshot(
    load_script, tiny_model_folder, tmp_path, capsys
) -> None:
    script = load_script("app_browser_test")
    browser = script.find_browser()
    if browser is None:
        pytest.skip("no Chromium on PATH (apt-get install -y chromium)")
    pytest.importorskip("playwright", reason="the browser test needs playwright (pip install)")
    out = tmp_path / "app.png"
    argv = ["--checkpoint", str(tiny_model_folder), "--out", str(out), "--no-install"]
    assert script.main([*argv, "--still-frames", "12", "--timeout", "120"]) == 0
    lines = capsys.readouterr().out.splitlines()
    at = lines.index(f"browser: {browser}")  # after Gradio's own closing line
    timings = dict(part.split("=") for part in lines[at + 1].split())
    steps = ["click_to_result_s", "click_to_3d_view_s", "click_to_animation_s"]
    assert list(timings) == ["page_load_s", *steps]
    assert lines[at + 2] == "3d_view_moves=True"
    seconds = [float(timings[step]) for step in steps]
    assert 0 < seconds[0] <= seconds[1] <= seconds[2]
    from PIL import Image

    with Image.open(out) as image:
        assert image.format == "PNG" and image.width == 1400 and image.height >= 1000
